"""The neighbours' table of LOG.md's "A virtual foot with a short heel": each folder's strict CPU sweeps
(Fig. 5 setting and held-out gait) against the untuned walk's CPU reading in toro_three_walks.

    python docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/neighbours/score.py
"""
import glob
import json
import os

import numpy as np

from experiments.tune_mjx_walk import compare

D = os.path.dirname(os.path.abspath(__file__))
ref = json.load(open(os.path.join(D, "..", "..", "..", "toro_three_walks", "result.json")))
for run in sorted(glob.glob(os.path.join(D, "*", "params.json"))) + [os.path.join(D, "..", "params.json")]:
    run = os.path.dirname(run)
    p = json.load(open(os.path.join(run, "params.json")))["params"]
    heel, toe = 50 * p["foot_length"] - 100 * p["foot_shift"], 50 * p["foot_length"] + 100 * p["foot_shift"]
    row = [f"heel {heel:.2f} / toe {toe:.2f} cm"]
    for key, sub in (("validation", "sweep"), ("heldout", "heldout")):
        doc = json.load(open(os.path.join(run, sub, "results.json")))
        c = compare({"directions_deg": ref[key]["directions_deg"], "ankle+step": ref[key]["before"]["ankle+step"]},
                    {"directions_deg": doc["directions_deg"], "ankle+step": doc["max_push_ns"]["ankle+step"]})
        d = np.subtract(c["after"]["ankle+step"], c["before"]["ankle+step"])
        row.append(f"{100 * (c['area_ratio'] - 1):+.1f} %, worst {c['worst_change_ns']:+.0f} N s at "
                   f"{[int(x) for x in np.asarray(c['directions_deg'])[d == d.min()]]}")
    print(" | ".join(row))
