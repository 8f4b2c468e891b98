"""Which tuned leaf loses toro's 285-degree push? Tuned params (frozen_swing_velmix_gpu), each leaf
reverted to the untuned value in turn, pushes at 285 deg over 18..25 N s (CPU, float32, 3 s settle)."""
import json, sys, time
import numpy as np
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
from dcmjax.tune_walk import apply_params, load_params_for

run = sys.argv[1] if len(sys.argv) > 1 else "docs/tune_mjx_walk/toro_frozen_swing_velmix_gpu/result.json"
direction = float(sys.argv[2]) if len(sys.argv) > 2 else 285.0
b = MjxWalkSweepBackend(robot="toro")
base = b.params
tuned = load_params_for(run, b.h)
d = json.load(open(run))
from dcmjax.walk_params import export_params, from_params
untuned = {**export_params(from_params(b.h), b.h), "replan": 0.0}  # the robot's defaults, the paper's walk
print("tuned", {k: round(float(v), 4) for k, v in tuned.items()})
variants = {"untuned": untuned, "tuned": tuned}
for k in tuned:
    if k in ("d_rot",):
        continue
    p = dict(untuned); p[k] = tuned[k]
    if k == "k_rot":
        p["d_rot"] = tuned["d_rot"]
    variants[f"untuned, {k} tuned"] = p
for k in tuned:
    if k == "d_rot":
        continue
    p = dict(tuned); p[k] = untuned[k]
    if k == "k_rot":
        p["d_rot"] = untuned["d_rot"]
    variants[f"tuned, {k} untuned"] = p
imp = np.arange(float(sys.argv[4]), float(sys.argv[5])) if len(sys.argv) > 5 else np.arange(18.0, 26.0)
rows = {}
for name, p in variants.items():
    t0 = time.time()
    b.params = apply_params(base, p)
    r = b.evaluate(np.ones_like(imp), np.full_like(imp, np.deg2rad(direction)), imp)
    rows[name] = r["recovered"].tolist()
    tf = np.round(r["t_fall"], 2)
    print(f"{name:28s} " + " ".join("ok  " if ok else f"{t:4.1f}" for ok, t in zip(r["recovered"], tf)), f"({time.time()-t0:.0f} s)", flush=True)
json.dump({"impulses": imp.tolist(), "direction_deg": direction, "run": run, "recovered": rows}, open(sys.argv[3] if len(sys.argv) > 3 else "out/diag285/diag.json", "w"), indent=1)
