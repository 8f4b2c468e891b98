"""The cpu_strict/summary.json of a tuning run: its CPU strict sweeps (copied into the run's
cpu_strict/sweep_after and heldout_after) against the untuned walk's CPU reading committed in
toro_three_walks, as experiments.tune_mjx_walk.compare records a validation.

    python docs/tune_mjx_walk/toro_guard4_gpu/cpu_summary.py RUN_DIR   (e.g. docs/tune_mjx_walk/toro_guard5_gpu)
"""
import json
import os
import sys

from experiments.tune_mjx_walk import compare

run = sys.argv[1]
ref = json.load(open("docs/tune_mjx_walk/toro_three_walks/result.json"))
out = {"what": "strict (--refine full) 24-direction walking MJX sweeps on this project's 2-core CPU (JAX's default "
               "float32) of the params in params_file, 2026-12-22; 'before' is the untuned walk's CPU reading committed "
               "in docs/tune_mjx_walk/toro_three_walks/result.json (same CPU)",
       "params_file": os.path.join(run, "result.json"),
       "command": "python -m experiments.fig5_polar_sweep --backend mjx --robot toro --directions 24 --strategies "
                  "ankle+step --refine full --params PARAMS --out DIR [--t-ss 0.7 --t-ds 0.2 --push-time 0.25]"}
for key, sub in (("validation", "sweep_after"), ("heldout", "heldout_after")):
    path = os.path.join(run, "cpu_strict", sub, "results.json")
    if os.path.isfile(path):
        doc = json.load(open(path))
        after = {"directions_deg": doc["directions_deg"], "ankle+step": doc["max_push_ns"]["ankle+step"]}
        before = {"directions_deg": ref[key]["directions_deg"], "ankle+step": ref[key]["before"]["ankle+step"]}
        t = doc["config"]["timing"]
        out[key] = compare(before, after, wall_s=t["first_call_s"] + t.get("later_calls_s", 0))
        print(run, key, round(out[key]["area_ratio"], 4), out[key]["worst_change_ns"])
json.dump(out, open(os.path.join(run, "cpu_strict", "summary.json"), "w"), indent=1)
