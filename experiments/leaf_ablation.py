"""``python -m experiments.leaf_ablation --run DIR/result.json --direction DEG --impulses START STOP STEP``:
which tuned leaf costs (or buys) a direction. The walking MJX robot is pushed in one direction
over a range of impulses with: the untuned parameters (the robot's defaults, the paper's walk:
``replan`` 0), the tuned ones (the run's ``params``), the tuned ones with each leaf put back to
its untuned value, and the untuned ones with each leaf alone tuned. Each variant's row shows,
per impulse, whether the robot recovered or when it fell [s after the push start], and the
strict reading within the range (the largest impulse below the first fall).

A tuning run's strict sweep says *that* a direction got worse; this says which parameter did
it, and whether alone or only together with others (e.g. toro's 285 degrees: the tuned trunk
stiffness alone takes it from 24 to 21 N s). The walk and the push are the walking MJX sweep's
(every ``experiments.fig5_polar_sweep`` setting option, e.g. ``--t-ss/--t-ds/--push-time`` for
another walk; the impulses as ``experiments.impulse_scan`` takes them). Writes
``DIR/results.json`` (``--out``): the variants' parameters and outcomes.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np


def ablation_variants(tuned: dict, untuned: dict) -> dict:
    """``{name: params}``: 'untuned', 'tuned', then for each leaf of ``tuned`` (``d_rot`` goes
    with ``k_rot``; a leaf the untuned set lacks is left out) 'tuned, LEAF untuned' and
    'untuned, LEAF tuned'. Every variant holds every key of ``tuned``."""
    leaves = [k for k in tuned if k != "d_rot" and k in untuned]
    tuned, untuned = dict(tuned), {**tuned, **untuned}
    tied = {"k_rot": ("k_rot", "d_rot")}
    out = {"untuned": dict(untuned), "tuned": dict(tuned)}
    for k in leaves:
        keys = tied.get(k, (k,))
        out[f"tuned, {k} untuned"] = {**tuned, **{q: untuned[q] for q in keys if q in untuned}}
    for k in leaves:
        keys = tied.get(k, (k,))
        out[f"untuned, {k} tuned"] = {**untuned, **{q: tuned[q] for q in keys if q in tuned}}
    return out


def untuned_params(robot, tuned: dict) -> dict:
    """The robot's untuned walk as the keys ``tuned`` carries: its defaults, ``replan`` 0 (the
    paper's walk) where the run tuned one, and where it tuned the stepping law's velocity mix
    apart, the untuned one (the robot file's ``step_vel_mix``, else the untuned ``vel_mix``,
    which is what the stepping law judges by default); a tuned virtual-foot shift goes back to
    0 (the centred foot)."""
    from dcmjax.walk_params import export_params, from_params

    untuned = export_params(from_params(robot), robot)
    if "replan" in tuned:
        untuned["replan"] = 0.0
    if "step_vel_mix" in tuned:
        own = robot.defaults["controller"].get("step_vel_mix")
        untuned["step_vel_mix"] = float(untuned["vel_mix"] if own is None else own)
    if "foot_shift" in tuned:
        untuned["foot_shift"] = 0.0
    return untuned


def run_ablation(backend, variants: dict, direction_deg: float, impulses, strategy_value: float = 1.0,
                 progress=print) -> dict:
    """Each variant's pushes on ``backend`` (:class:`~dcmjax.sim.mjx_walk_backend.MjxWalkSweepBackend`;
    ``strategy_value`` 1: ankle + stepping), one batched call a variant. ``backend.params`` is
    restored after. Returns ``{name: {"params", "recovered", "t_fall_s", "strict_ns"}}``."""
    from dcmjax.tune_walk import apply_params
    from experiments.impulse_scan import scan_outcomes, strict_reading

    imp = np.asarray(impulses, float)
    base, out = backend.params, {}
    try:
        for name, p in variants.items():
            t0 = time.perf_counter()
            backend.params = apply_params(base, p)
            r = scan_outcomes(backend, strategy_value, direction_deg, imp)
            ok = np.asarray(r["recovered"], bool)
            t_fall = [None if o else round(float(t), 3) for o, t in zip(ok, r["t_fall"])]
            out[name] = {"params": {k: float(v) for k, v in p.items()}, "recovered": ok.tolist(), "t_fall_s": t_fall,
                         "strict_ns": strict_reading(imp, ok)}
            if progress:
                cells = " ".join("  ok" if o else f"{t:4.1f}" for o, t in zip(ok, t_fall))
                progress(f"{name:28s} {cells}   {out[name]['strict_ns']:5.1f}  ({time.perf_counter() - t0:.0f} s)")
    finally:
        backend.params = base
    return out


def parse(argv=None):
    from experiments.fig5_polar_sweep import build_parser
    from experiments.impulse_scan import add_scan_args

    ap = add_scan_args(build_parser(__doc__))  # the sweep's setting options (--directions is unused)
    ap.add_argument("--run", required=True, help="a tuning result (experiments.tune ... --out DIR: DIR/result.json)")
    ap.set_defaults(backend="mjx", out="out/leaf_ablation")
    return ap.parse_args(argv)


def main(argv=None) -> dict:
    a = parse(argv)
    if a.backend != "mjx" or a.mjx_standing:
        raise ValueError("backend: the leaf ablation runs the walking MJX robot (--backend mjx, not standing)")
    if a.params:
        raise ValueError("params: the variants come from --run; leave --params out")
    from dcmjax.robots import load_robot
    from dcmjax.walk_params import load_params_for

    tuned = load_params_for(a.run, load_robot(a.robot or "toro", mjcf=a.mjcf), "run")  # before anything is traced
    from experiments.impulse_scan import scan_setup

    robot, backend, imp, strategy = scan_setup(a)
    untuned = untuned_params(robot, tuned)
    variants = ablation_variants(tuned, untuned)
    print(f"{robot.name}, {a.direction:g} deg, {a.strategy}, impulses {imp.tolist()} N s; {a.run}")
    print(f"{'variant':28s} " + " ".join(f"{v:4.0f}" for v in imp) + "   strict")
    rows = run_ablation(backend, variants, a.direction, imp, strategy)
    gait = backend.params.gen.gait
    doc = {"run": a.run, "robot": robot.name, "direction_deg": a.direction, "strategy": a.strategy,
           "impulses_ns": imp.tolist(), "setting": {"t_ss": float(gait.t_ss), "t_ds": float(gait.t_ds),
                                                     "push_time": a.push_time, "settle": a.settle},
           "variants": rows}
    os.makedirs(a.out, exist_ok=True)
    with open(os.path.join(a.out, "results.json"), "w") as f:
        json.dump(doc, f, indent=1)
    print(f"wrote {os.path.join(a.out, 'results.json')}")
    return doc


if __name__ == "__main__":
    try:
        main()
    except ValueError as e:
        sys.exit(f"error: {e}")
