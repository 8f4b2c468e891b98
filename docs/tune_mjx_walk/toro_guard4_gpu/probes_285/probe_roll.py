"""Probe: a trunk roll gain apart from pitch/yaw (k_rot as a world-frame (3,) gain) at 285 deg."""
import numpy as np
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
from dcmjax.tune_walk import apply_params
from dcmjax.walk_params import load_params_for
from experiments.impulse_scan import scan_outcomes, strict_reading
b = MjxWalkSweepBackend(robot="toro")
base = b.params
imp = np.arange(16.0, 26.0)
for run in ("docs/tune_mjx_walk/toro_guard4_gpu/run/result.json", "docs/tune_mjx_walk/toro_guard5_gpu/result.json"):
    t = load_params_for(run, b.h)
    k = float(t["k_rot"])
    print(run, "k_rot", round(k, 1))
    for kx, ky in ((k, k), (800.0, k), (1000.0, k), (1300.0, k), (k, 1000.0)):
        kv = np.array([kx, ky, k]); p = {**t, "k_rot": kv, "d_rot": 0.1 * kv}
        b.params = apply_params(base, p)
        r = scan_outcomes(b, 1.0, 285.0, imp)
        ok = r["recovered"]
        strict = strict_reading(imp, ok)
        print(f"  roll {kx:6.0f} pitch {ky:6.0f}: " + " ".join("ok " if o else f"{tf:3.1f}" for o, tf in zip(ok, r["t_fall"])), strict, flush=True)
b.params = base
