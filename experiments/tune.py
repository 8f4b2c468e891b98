"""Tune the virtual foot and K_xi by gradient descent through the LIP rollout.

    python -m experiments.tune --backend lip --steps 50 --out out/tune
    python -m experiments.tune --backend lip --robot unitree_g1 --boundary docs/fig5_lip_unitree_g1_results.json --out out/tune_g1
    python -m experiments.fig5_polar_sweep --backend lip --params out/tune/tuned.json --out out/fig5_tuned
    python -m experiments.tune --backend mjx --steps 10 --out out/tune   # -> DIR/tuned_mjx.json (K_xi, kd)

Writes DIR/tuned.json ({"params": {foot_length, foot_width, k_xi}, "log": [...], "config": {...}};
foot sizes are FULL lengths [m]) and DIR/loss.png (loss and parameters over the steps).
The objective and the parametrisation are documented in ``dcmjax/tune.py``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

from experiments.robot_args import add_robot_args, load


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", choices=["lip", "mjx", "mjx-walk"], default="lip",
                    help="lip: the LIP; mjx: the standing humanoid; mjx-walk: the walking humanoid (dcmjax.tune_walk)")
    ap.add_argument("--boundary", default=None,
                    help="mjx-walk: results.json of the robot's walking Fig. 5 sweep (its measured boundary); lip with "
                         "another --robot: its LIP sweep's results.json")
    ap.add_argument("--validate-refine", choices=["bisect", "dense", "full"], default=None,
                    help="mjx-walk: the validation sweeps' refinement (default: the sweep's own; full: every 1 N s level, the strict first "
                         "failure; for robots whose recovery is not monotone in the impulse)")
    ap.add_argument("--validate-directions", type=int, default=24,
                    help="mjx-walk: directions of the before/after MJX sweep (0: skip)")
    ap.add_argument("--validate-ensemble", type=float, nargs=2, default=None, metavar=("K", "DT"),
                    help="mjx-walk: also read the validations (Fig. 5 setting and held out) at K push start times DT s "
                         "apart around the setting's, as push-phase maps, and compare each direction's median over "
                         "them (a steadier reading than one push time)")
    ap.add_argument("--heldout", nargs=3, type=float, default=(0.7, 0.2, 0.25), metavar=("T_SS", "T_DS", "PUSH_TIME"),
                    help="mjx-walk: the held-out validation setting (default 0.7 0.2 0.25 s); see --no-heldout")
    ap.add_argument("--no-heldout", action="store_true", help="mjx-walk: skip the held-out validation sweeps")
    ap.add_argument("--lip-params", default=None,
                    help="mjx-walk: a LIP tuning result (experiments.tune --backend lip) to run on the MJX sweep too")
    ap.add_argument("--steps", type=int, default=50, help="optimizer steps")
    ap.add_argument("--lr", type=float, default=0.1, help="Adam learning rate (in the unconstrained theta)")
    ap.add_argument("--out", default="out/tune", help="output folder")
    ap.add_argument("--small", action="store_true", help="fast run: 4 directions, short horizon, 3 steps")
    ap.add_argument("--directions", type=int, default=None, help="push directions in the batch (default 8)")
    ap.add_argument("--horizon", type=float, default=None, help="simulated time after the push start [s] (default 1.5)")
    ap.add_argument("--w-dev", type=float, default=None, help="weight of the small-push footstep change (default 1)")
    ap.add_argument("--tune-swing-speed", action="store_true",
                    help="also tune the swing speed (saved in tuned.json; fig5_polar_sweep ignores it)")
    ap.add_argument("--init", type=float, nargs=3, default=None, metavar=("LENGTH", "WIDTH", "K_XI"),
                    help="initial virtual foot (full length, width [m]) and K_xi [1/s] (default: the paper's "
                         "0.10 0.06 3.0; --backend lip with another --robot: the robot file's)")
    ap.add_argument("--float32", action="store_true", help="run in float32 (default float64)")
    ap.add_argument("--no-eval", action="store_true", help="skip the small-push footstep evaluation before/after")
    ap.add_argument("--gradient", choices=["jvp", "smoothed"], default="jvp",
                    help="mjx-walk: forward mode (exact, of the loss's local smooth piece) or the antithetic estimate "
                         "of the Gaussian-smoothed loss's gradient (dcmjax.smoothed_grad; sees falls and touchdowns "
                         "that switch with the parameters)")
    ap.add_argument("--init-params", default=None, metavar="RESULT_JSON",
                    help="mjx-walk: start from the params of a tuning result (either backend; the rest at the "
                         "robot's defaults), e.g. the LIP tuner's optimum")
    ap.add_argument("--ladder", type=float, nargs="+", default=None, metavar="FACTOR",
                    help="mjx-walk: the ladder objective over these ascending factors of the boundary per direction "
                         "(the sweep's own measure, soft; needs --gradient smoothed)")
    ap.add_argument("--deterministic", action="store_true",
                    help="mjx-walk: XLA's deterministic GPU ops (--xla_gpu_deterministic_ops) for the tuning and its "
                         "validation sweeps: the same run twice gives the same result, at about half the rollout rate "
                         "(no effect on a CPU)")
    ap.add_argument("--w-worst", type=float, default=None,
                    help="mjx-walk, --ladder: weight of the shortfall below the measured boundary, mean over the "
                         "directions of relu(1 - J/b) (default 1; larger guards the worst direction more)")
    ap.add_argument("--max-drop", type=float, default=None, metavar="NS",
                    help="mjx-walk, --ladder: guard the aim 'no direction more than NS N s worse': one more push per "
                         "direction and setting at its measured boundary - NS, whose falls are an exact penalty in "
                         "the loss; the result is the best step where all of them stand (default: no guard)")
    ap.add_argument("--guard-levels", type=int, default=None, metavar="L",
                    help="mjx-walk, --max-drop: L floor pushes per direction, 1 N s apart (the strict sweep's "
                         "resolution) from boundary - NS down: the sweep reads the first failure, and a walking robot "
                         "can fall at a smaller push and stand at a larger one (default 1)")
    ap.add_argument("--backtracks", type=int, default=None, metavar="R",
                    help="mjx-walk, --max-drop: take back a step where a floor push falls that stood at the start, "
                         "and retry it at half length, up to R times in a row before the run stops (default: no "
                         "backtracking, the guard only ranks the steps)")
    ap.add_argument("--finish", action="store_true",
                    help="mjx-walk: take no more steps: write result.json (and run the validations) from OUT/checkpoint.json, "
                         "left by the same command that a time limit killed; the parameters are the logged step the "
                         "loop would have returned (the guard's choice)")
    ap.add_argument("--replan", type=float, default=None,
                    help="mjx-walk: tune on a walk that re-plans with each adjusted footstep (GeneratorParams.replan "
                         "in [0, 1]); the tuned params carry it and every validation sweep runs with it")
    ap.add_argument("--tune-replan", type=float, default=None, metavar="START",
                    help="mjx-walk: tune the walk's re-planning share (GeneratorParams.replan, sigmoid in (0, 1)) as "
                         "one more leaf, started at START in (0, 1); the validation's 'before' is the paper's walk "
                         "(replan 0), 'after' the tuned share (not with --replan)")
    ap.add_argument("--tune-step-vel-mix", type=float, default=None, metavar="START",
                    help="mjx-walk: tune the stepping law's velocity mix (TscParams.step_vel_mix, sigmoid in (0, 1)) "
                         "as one more leaf apart from vel_mix (then the tracking law's alone), started at START in "
                         "(0, 1); the validation's 'before' is the robot's own walk")
    ap.add_argument("--tune-foot-shift", type=float, default=None, metavar="START",
                    help="mjx-walk: tune the virtual foot's forward shift along the foot (foot_shift [m], heel L/2 - "
                         "shift, toe L/2 + shift; tanh-bounded so that the foot stays inside the sole around the "
                         "ankle) as one more leaf foot_x, started at START m; the validation's 'before' is the "
                         "robot's centred foot")
    ap.add_argument("--aux-setting", type=float, nargs=3, action="append", default=None,
                    metavar=("T_SS", "T_DS", "PUSH_TIME"),
                    help="mjx-walk: one more walk in the objective beside the Fig. 5 setting (its gait, and the push "
                         "time into its single support); repeatable, each with an --aux-boundary; never the held-out "
                         "setting")
    ap.add_argument("--aux-boundary", action="append", default=None, metavar="RESULTS_JSON",
                    help="mjx-walk: the measured walking Fig. 5 results of each --aux-setting (in order)")
    ap.add_argument("--push-jitter", type=float, nargs=2, default=None, metavar=("K", "DT"),
                    help="mjx-walk: run each boundary push of the objective at K push start times DT s apart around "
                         "the setting's (every walk); the ladder's soft maximum is then the mean over them, the "
                         "ensemble --validate-ensemble reads (K times the boundary rollouts)")
    ap.add_argument("--freeze", nargs="+", default=None, metavar="LEAF",
                    help="mjx-walk: hold these leaves at their start values (of --init-params or the robot's "
                         "defaults) and tune the others; leaves: foot_l foot_w k_xi vel_mix k_rot sw_frac, replan "
                         "with --tune-replan, step_vel_mix with --tune-step-vel-mix, foot_x with --tune-foot-shift")
    ap.add_argument("--sigma", type=float, default=0.15, help="--gradient smoothed: smoothing scale in theta units")
    ap.add_argument("--samples", type=int, default=6, help="--gradient smoothed: antithetic pairs per step")
    ap.add_argument("--no-progress", action="store_true")
    add_robot_args(ap)
    return ap.parse_args(argv)


def plot_log(path, log, sole=(0.19, 0.095)):
    """Loss, virtual foot and gains over the steps; ``sole`` (full length, width) [m]: the
    real foot drawn as the virtual foot's bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = [e["step"] for e in log]
    fig, ax = plt.subplots(1, 3, figsize=(13, 3.6))
    ax[0].plot(steps, [e["loss"] for e in log], "k-o", ms=3, label="loss")
    ax[0].plot(steps, [e["robust"] for e in log], "-", label="R (robustness)")
    ax[0].plot(steps, [e["loss"] - e["robust"] for e in log], "-", label="w_dev D / dev_scale")
    ax[0].set_xlabel("step"), ax[0].set_title("objective"), ax[0].legend(fontsize=8)
    ax[1].plot(steps, [100 * e["foot_length"] for e in log], label="virtual foot length")
    ax[1].plot(steps, [100 * e["foot_width"] for e in log], label="virtual foot width")
    ax[1].axhline(100 * sole[0], color="grey", ls=":", lw=0.8), ax[1].axhline(100 * sole[1], color="grey", ls=":", lw=0.8)
    ax[1].set_xlabel("step"), ax[1].set_ylabel("[cm]")
    ax[1].set_title(f"virtual foot (real: {100 * sole[0]:.3g} x {100 * sole[1]:.3g} cm)")
    ax[1].legend(fontsize=8)
    ax[2].plot(steps, [e["k_xi"] for e in log], label="K_xi [1/s]")
    if "swing_speed" in log[0]:
        ax[2].plot(steps, [e["swing_speed"] for e in log], label="swing speed [m/s]")
    ax[2].set_xlabel("step"), ax[2].set_title("gains"), ax[2].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _setup(a):
    """Check the common options, pick the precision, return the dcmjax.tune module."""
    if a.steps < 0:
        sys.exit(f"error: steps: must be >= 0, got {a.steps}")
    import jax

    if not a.float32:
        jax.config.update("jax_enable_x64", True)
    from dcmjax import tune

    return tune


def _lip_setting(a, cfg):
    """The LIP tuner's setting: the paper's (toro, the default) or, for another ``--robot``
    / ``--mjcf``, the robot's LIP (mass, CoM height, gait, sole, limits, as
    ``fig5_polar_sweep --backend lip --robot``) with its LIP sweep as the boundary
    (``--boundary``, required) and the small pushes scaled by its smallest boundary value as
    the paper's are by the paper's smallest (16 N s). Returns (base LipParams or None, sole or None,
    cfg, init, evaluation impulses, the walk's step_length/width); ValueError naming the option."""
    from dcmjax import tune as T

    if a.robot == "toro" and not a.mjcf:
        if a.boundary:  # it would be ignored: the paper's setting has the paper's boundary
            raise ValueError(f"boundary: the LIP tuner in the paper's setting (toro) uses the paper's Fig. 5 "
                             f"boundary; --boundary ({a.boundary}) is for another --robot")
        return None, None, cfg, tuple(a.init or T.PAPER_INIT), T.EVAL_IMPULSES, {}
    from dcmjax.tune_walk import boundary_of
    from experiments import fig5_polar_sweep
    from experiments.robot_args import resolve

    if not a.boundary:
        raise ValueError(f"boundary: the LIP tuner on {a.robot} needs --boundary, the results.json of its LIP sweep "
                         f"(python -m experiments.fig5_polar_sweep --backend lip --robot {a.robot})")
    ns = fig5_polar_sweep.parse(["--backend", "lip", "--robot", a.robot] + (["--mjcf", a.mjcf] if a.mjcf else []))
    resolve(ns)
    base = fig5_polar_sweep.lip_params_from_args(ns)
    deg = np.arange(cfg.directions) * 360.0 / cfg.directions
    try:
        jb = boundary_of(a.boundary, deg)
    except (OSError, KeyError, ValueError) as e:
        raise ValueError(f"boundary: {a.boundary} is not a Fig. 5 results.json with an ankle+step column ({e})") from None
    scale = float(np.min(jb) / np.min(T.PAPER_BOUNDARY_NS))
    cfg = cfg._replace(boundary_ns=tuple(float(j) for j in jb),
                       small_impulses=tuple(scale * j for j in cfg.small_impulses))
    init = tuple(a.init) if a.init else (*ns.virtual_foot, ns.k_xi)
    walk = {"step_length": float(ns.step_length), "width": float(ns.step_limits[3])}
    return base, tuple(ns.sole), cfg, init, tuple(scale * j for j in T.EVAL_IMPULSES), walk


def main(argv=None):
    a = parse(argv)
    if a.backend == "mjx":
        return main_mjx(a)
    if a.backend == "mjx-walk":
        from experiments.tune_mjx_walk import main_mjx_walk

        if a.steps < 0:
            sys.exit(f"error: steps: must be >= 0, got {a.steps}")
        return main_mjx_walk(a)
    T = _setup(a)
    cfg = T.SMALL_CONFIG if a.small else T.TuneConfig()
    steps = 3 if a.small else a.steps
    over = {k: v for k, v in (("directions", a.directions), ("horizon", a.horizon), ("w_dev", a.w_dev)) if v is not None}
    cfg = cfg._replace(**over)
    t0 = time.perf_counter()
    try:
        base, sole, cfg, init, eval_impulses, walk = _lip_setting(a, cfg)
        theta0 = T.from_params(*init, swing_speed=3.0 if a.tune_swing_speed else None, sole=sole)
    except ValueError as e:
        sys.exit(f"error: {e}")
    obj = T.make_objective(cfg, base=base, sole=sole, **walk)
    print(f"batch: {len(T.push_batch(cfg)[1])} pushes, horizon {cfg.horizon} s "
          f"({int(round(cfg.horizon / float(obj.base.dt)))} ticks), {steps} steps, lr {a.lr}")
    theta, log = T.tune(obj, theta0, steps=steps, lr=a.lr, progress=not a.no_progress)
    wall_tune = time.perf_counter() - t0
    config = {"backend": a.backend, "steps": steps, "lr": a.lr, "small": a.small, "dtype": str(obj.backend.dtype),
              "objective": cfg._asdict(), "init": list(init), "tune_swing_speed": a.tune_swing_speed,
              "robot": a.robot, "sole": None if sole is None else list(sole), "boundary_file": a.boundary,
              "best_step": min(log, key=lambda e: e["loss"])["step"], "wall_s": wall_tune}
    if not a.no_eval:
        for key, th in (("eval_small_push_before", theta0), ("eval_small_push_after", theta)):
            config[key] = T.footstep_deviation(T.to_params(th, obj.backend.params, sole), impulses=eval_impulses, **walk)
    os.makedirs(a.out, exist_ok=True)
    doc = T.save_result(os.path.join(a.out, "tuned.json"), theta, log, config, sole=sole)
    plot_log(os.path.join(a.out, "loss.png"), log, *([] if sole is None else [sole]))
    p0 = log[0]
    p = doc["params"]
    print(f"\nloss {log[0]['loss']:.4f} -> {min(e['loss'] for e in log):.4f} (best step {config['best_step']})")
    print(f"virtual foot {100 * p0['foot_length']:.2f} x {100 * p0['foot_width']:.2f} cm -> "
          f"{100 * p['foot_length']:.2f} x {100 * p['foot_width']:.2f} cm; K_xi {p0['k_xi']:.3f} -> {p['k_xi']:.3f} 1/s"
          + (f"; swing speed {p0['swing_speed']:.2f} -> {p['swing_speed']:.2f} m/s" if "swing_speed" in p else ""))
    if not a.no_eval:
        b, c = config["eval_small_push_before"], config["eval_small_push_after"]
        print(f"small pushes (<= {max(eval_impulses):.3g} N s, 12 dirs x 4, 3 s): mean total footstep change "
              f"{1000 * b['mean_total_change_m']:.2f} -> {1000 * c['mean_total_change_m']:.2f} mm")
    print(f"wall time {time.perf_counter() - t0:.1f} s (tuning {wall_tune:.1f} s); wrote {a.out}/tuned.json, loss.png")
    return doc


def main_mjx(a):
    """--backend mjx: tune K_xi and kd of the standing full-body humanoid by forward-mode
    gradients (jax.jacfwd; see dcmjax/tune.py, MJX section). Writes DIR/tuned_mjx.json.
    --small: one push, 75 physics steps, 3 optimizer steps; --horizon [s] sets the
    simulated time; --init's K_XI is the initial gain (its foot sizes are ignored)."""
    T = _setup(a)
    cfg = T.MJX_SMALL_CONFIG if a.small else T.MjxTuneConfig()
    steps = 3 if a.small else a.steps
    if a.horizon is not None:
        n = int(round(a.horizon / 0.002))
        if n * 0.002 <= cfg.push_start + cfg.push_duration:
            sys.exit(f"error: horizon: must exceed the push end {cfg.push_start + cfg.push_duration} s, got {a.horizon}")
        cfg = cfg._replace(n_steps=n)
    t0 = time.perf_counter()
    try:
        robot = load(a)
        obj = T.make_objective_mjx(cfg, robot)
        theta0 = T.mjx_from_params(k_xi=(a.init or T.PAPER_INIT)[2], kd=float(obj.base.kd))
    except ValueError as e:
        sys.exit(f"error: {e}")
    dt = float(obj.humanoid.mj.opt.timestep)
    print(f"mjx: batch {len(cfg.impulses)} pushes {list(cfg.impulses)} N s at {list(cfg.directions_deg)} deg, "
          f"horizon {cfg.n_steps} steps ({cfg.n_steps * dt:.3f} s), {steps} steps, lr {a.lr}, gradients by jax.jacfwd "
          f"(model opt.iterations = {obj.humanoid.mj.opt.iterations}: no reverse mode through the solver's while loop)")
    vg = T.mjx_value_and_jacfwd(obj)
    config = {"backend": "mjx", "robot": robot.describe(), "steps": steps, "lr": a.lr, "small": a.small, "dtype": str(obj.dtype),
              "objective": cfg._asdict(), "init": {"k_xi": (a.init or T.PAPER_INIT)[2], "kd": float(obj.base.kd)},
              "gradient": "forward mode (jax.jacfwd)"}
    if not a.float32:
        chk = T.check_gradients_mjx(obj, theta0, h=1e-4, value_and_grad=vg)
        config["gradient_check"] = {"h": 1e-4, **chk}
        for k, c in chk.items():
            print(f"grad check {k}: jacfwd {c['autodiff']:.8g} fd {c['fd']:.8g} rel_err {c['rel_err']:.2e}")
    theta, log = T.tune_mjx(obj, theta0, steps=steps, lr=a.lr, progress=not a.no_progress, value_and_grad=vg)
    config["best_step"] = min(log, key=lambda e: e["loss"])["step"]
    config["wall_s"] = time.perf_counter() - t0
    os.makedirs(a.out, exist_ok=True)
    doc = T.save_result_mjx(os.path.join(a.out, "tuned_mjx.json"), theta, log, config)
    p0, p = log[0], doc["params"]
    print(f"\nloss {p0['loss']:.4f} -> {min(e['loss'] for e in log):.4f} (best step {config['best_step']}); "
          f"K_xi {p0['k_xi']:.3f} -> {p['k_xi']:.3f} 1/s, kd {p0['kd']:.2f} -> {p['kd']:.2f} N m s/rad")
    print(f"wall time {config['wall_s']:.1f} s; wrote {a.out}/tuned_mjx.json")
    return doc


if __name__ == "__main__":
    main()
