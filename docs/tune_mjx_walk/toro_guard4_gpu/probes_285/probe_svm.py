"""Probe: guard4's tuned params with the stepping law's velocity mix apart (step_vel_mix) at 285 deg."""
import json, numpy as np
from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
from dcmjax.walk_params import export_params, from_params, load_params_for
from experiments.leaf_ablation import run_ablation
b = MjxWalkSweepBackend(robot="toro")
for run in ("docs/tune_mjx_walk/toro_guard4_gpu/run/result.json", "docs/tune_mjx_walk/toro_guard5_gpu/result.json"):
    t = load_params_for(run, b.h)
    v = {"tuned": t, **{f"tuned, step_vel_mix {s}": {**t, "step_vel_mix": s} for s in (0.3, 0.4, 0.5, 0.6, 0.7)}}
    print(run)
    run_ablation(b, v, 285.0, np.arange(16.0, 26.0))
