import json, sys, os, shutil, numpy as np
run, fig5_dir, held_dir = sys.argv[1], sys.argv[2], (sys.argv[3] if len(sys.argv) > 3 else None)
ref = json.load(open("docs/tune_mjx_walk/toro_three_walks/result.json"))
area = lambda v: float(np.pi * np.mean(np.asarray(v, float) ** 2))
out = {"what": "strict (--refine full) 24-direction walking MJX sweeps on this project's 2-core CPU (JAX's default float32) of the params in params_file, 2026-12-22; 'before' is the untuned walk's CPU reading committed in docs/tune_mjx_walk/toro_three_walks/result.json (same CPU)",
       "params_file": f"docs/tune_mjx_walk/{run}/result.json",
       "command": "python -m experiments.fig5_polar_sweep --backend mjx --robot toro --directions 24 --strategies ankle+step --refine full --params PARAMS --out DIR [--t-ss 0.7 --t-ds 0.2 --push-time 0.25]"}
dst = f"docs/tune_mjx_walk/{run}/cpu_strict"
for key, d, refkey in (("validation", fig5_dir, "validation"), ("heldout", held_dir, "heldout")):
    if not d:
        continue
    doc = json.load(open(f"{d}/results.json"))
    b, a = ref[refkey]["before"]["ankle+step"], doc["max_push_ns"]["ankle+step"]
    diff = np.subtract(a, b)
    out[key] = {"directions_deg": doc["directions_deg"], "before": b, "after": a, "area_before": area(b), "area_after": area(a),
                "area_ratio": area(a) / area(b), "worst_change_ns": float(diff.min()),
                "worst_direction_deg": float(doc["directions_deg"][int(np.argmin(diff))]),
                "wall_s": doc["config"]["timing"]["first_call_s"] + doc["config"]["timing"].get("later_calls_s", 0)}
    os.makedirs(f"{dst}/{'sweep_after' if key == 'validation' else 'heldout_after'}", exist_ok=True)
    for f in ("results.json", "results.csv", "polar.png"):
        shutil.copy(f"{d}/{f}", f"{dst}/{'sweep_after' if key == 'validation' else 'heldout_after'}/{f}")
    print(run, key, round(out[key]["area_ratio"], 4), out[key]["worst_change_ns"], out[key]["worst_direction_deg"], diff.astype(int).tolist())
json.dump(out, open(f"{dst}/summary.json", "w"), indent=1)
