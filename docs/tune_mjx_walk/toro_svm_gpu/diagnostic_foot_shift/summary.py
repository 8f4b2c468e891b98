"""summary.json and the polar plots of this folder: the shifted virtual foot against the untuned walk,
read in the same run of push-phase maps (ensemble/, each direction's median over three push times and
each time alone) and, for the single strict sweeps (sweep/, heldout/), against the untuned walk's CPU
reading committed in toro_three_walks (as toro_svm_gpu's other diagnostics are).

    python docs/tune_mjx_walk/toro_svm_gpu/diagnostic_foot_shift/summary.py
"""
import json
import os

import numpy as np

from dcmjax.plot import polar_plot
from experiments.tune_mjx_walk import compare, compare_ensemble

D = os.path.dirname(os.path.abspath(__file__))
rd = lambda *p: json.load(open(os.path.join(D, *p)))
ref = json.load(open(os.path.join(D, "..", "..", "toro_three_walks", "result.json")))
out = {"what": "toro_svm_gpu's parameters with the virtual foot 13.05 x 8.25 cm shifted 1.525 cm forward (heel 5 cm, "
               "toe 8.05 cm): a hand-set diagnostic, not a tuning result; strict (--refine full) 24-direction walking "
               "MJX sweeps on this project's 2-core CPU (float32), 2026-12-24",
       "params": rd("params.json")["params"]}
for key, sweep, ens in (("validation", "sweep", "fig5"), ("heldout", "heldout", "heldout")):
    doc = rd(sweep, "results.json")
    after = {"directions_deg": doc["directions_deg"], "ankle+step": doc["max_push_ns"]["ankle+step"]}
    before = {"directions_deg": ref[key]["directions_deg"], "ankle+step": ref[key]["before"]["ankle+step"]}
    out[key] = compare(before, after, reading="strict sweep at the setting's push time, against toro_three_walks' "
                                              "untuned CPU reading")
    u, s = rd("ensemble", "untuned", ens, "results.json"), rd("ensemble", "shifted", ens, "results.json")
    m = lambda r: {"directions_deg": r["directions_deg"], "ankle+step": r["max_push_ns"]["ankle+step"]}
    e = out[key + "_ensemble"] = compare_ensemble(m(u), m(s), s["push_times_s"])
    e["per_time"]["worst_change_ns"] = [float(np.min(np.subtract(a, b))) for a, b in
                                        zip(e["per_time"]["after"], e["per_time"]["before"])]
    k = s["fig5_slice"]
    polar_plot(os.path.join(D, f"polar_{ens}.png"), np.asarray(s["directions_deg"]),
               {"ankle+step, untuned": np.asarray(u["max_push_ns"]["ankle+step"][k]),
                "ankle+step, shifted foot": np.asarray(s["max_push_ns"]["ankle+step"][k])},
               title=f"toro, {'Fig. 5' if ens == 'fig5' else 'held out 0.7/0.2 s'} (push {s['push_times_s'][k]:g} s): "
                     f"untuned / shifted foot [N s]")
    print(f"{key}: strict {100 * (out[key]['area_ratio'] - 1):+.1f} %, worst {out[key]['worst_change_ns']:+.0f} N s; "
          f"same-run maps per time " + ", ".join(f"{100 * (r - 1):+.1f} % ({w:+.0f})" for r, w in
                                                 zip(e["per_time"]["area_ratio"], e["per_time"]["worst_change_ns"]))
          + f"; median {100 * (e['area_ratio'] - 1):+.1f} %, worst {e['worst_change_ns']:+.0f} N s")
json.dump(out, open(os.path.join(D, "summary.json"), "w"), indent=1)
