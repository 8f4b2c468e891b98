"""Maximum recoverable push per direction, ankle strategy alone vs ankle + stepping (Fig. 5).

    python -m experiments.fig5_polar_sweep --backend lip --directions 36 --out out/fig5

Writes DIR/results.json, DIR/results.csv, DIR/polar.png and DIR/cells.jsonl (every
evaluated rollout; a killed sweep restarted with the same options resumes from it).

Step-timing adaptation (issue 12, LIP and walking MJX backends): ``--strategies ankle,ankle+step,ankle+step+timing``
adds the third curve and the capturability bound with the step timing free in the same
bounds (``bound_timing_ns`` in results.json, dotted in the plot); ``--timing-limits`` sets
them (default :class:`dcmjax.TimingLimits`).
"""

from __future__ import annotations

import argparse
import functools
import os
import sys
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from experiments.robot_args import resolve
from experiments.startup import exit_now, start_device


def parse(argv=None):
    return build_parser().parse_args(argv)


def build_parser(doc=__doc__):
    ap = argparse.ArgumentParser(description=doc, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", choices=["lip", "mjx"], default="lip")
    ap.add_argument("--directions", type=int, default=36, help="number of push directions over 360 deg")
    ap.add_argument("--out", default="out/fig5", help="output folder")
    ap.add_argument("--resolution", type=float, default=1.0, help="final impulse resolution [N s]")
    ap.add_argument("--coarse-step", type=float, default=8.0, help="coarse impulse grid step [N s]")
    ap.add_argument("--max-impulse", type=float, default=80.0, help="largest impulse tried [N s]")
    ap.add_argument("--strategies", default="ankle,ankle+step",
                    help="comma list of: ankle, ankle+step, ankle+step+timing (LIP and walking MJX backends)")
    ap.add_argument("--timing-limits", type=float, nargs="+", default=argparse.SUPPRESS,
                    metavar="MIN_SS MAX_SS MIN_REMAINING [MIN_GAIN]",
                    help="step-timing adaptation: shortest and longest single support and shortest remaining "
                         "swing time a re-timing may ask for [s], and optionally the residual a re-timing must "
                         "gain [m] (default: dcmjax.TimingLimits(), 0.3 0.7 0.1 0)")
    ap.add_argument("--chunk", type=int, default=None, help="rollouts per batched call (default 2048)")
    ap.add_argument("--coarse-group", type=int, default=None,
                    help="coarse levels per pass, 0 = all in one pass (same result; default: 4 on a CPU, 0 otherwise)")
    ap.add_argument("--refine", choices=["bisect", "dense", "full"], default=None,
                    help="bracket refinement: bisection passes (CPU default) or every level in one pass (GPU default); "
                         "full: every level of every cell at --resolution in one pass, the maximum before the "
                         "first failure (robust where recovery is not monotone in the impulse)")
    ap.add_argument("--one-shape", action=argparse.BooleanOptionalAction, default=None,
                    help="pad every batch to --chunk, so one compilation serves the sweep (GPU default; "
                         "--chunk then defaults to the coarse grid's size)")
    ap.add_argument("--deterministic", action="store_true",
                    help="XLA's deterministic GPU ops (--xla_gpu_deterministic_ops): the same cells in every run "
                         "of the same program on the same card; the MJX rollouts run at about half the rate "
                         "(measured on an H200: 64 vs 115 rollouts/s)")
    ap.add_argument("--rollout-plan", choices=["scan", "staged"], default=None,
                    help="walking MJX rollouts as one scan program, or cut into stages compiled side by side "
                         "(dcmjax.sim.staged; the GPU default: a cold sweep compiles in a fraction of the time); "
                         "the same cells up to float32 boundary cells")
    ap.add_argument("--pad-batches", action="store_true",
                    help="pad each batch up to one power of two (the GPU default) instead of cutting it into several")
    ap.add_argument("--settle", type=float, default=3.0, help="simulated time after the push start [s]")
    ap.add_argument("--push-step", type=int, default=3, help="index of the right-stance step pushed (odd)")
    ap.add_argument("--push-time", type=float, default=0.05, help="push start into the single support [s]")
    ap.add_argument("--push-duration", type=float, default=0.1, help="push duration [s]")
    ap.add_argument("--robot", default=None,
                    help="robot name (toro, unitree_g1) or robot file; MJX default toro; LIP default: the paper's "
                         "setting (76 kg, 0.9 m, 19 x 9.5 cm soles), else the robot's mass, CoM height, soles, limits")
    ap.add_argument("--mjcf", default=None, help="override the robot file's MJCF path (your own model checkout)")
    ap.add_argument("--t-ss", type=float, default=None, help="single support [s] (default: the robot's, 0.5)")
    ap.add_argument("--t-ds", type=float, default=None, help="double support [s] (default: the robot's, 0.1)")
    ap.add_argument("--step-length", type=float, default=None, help="[m] (default: the robot's, 0.15)")
    ap.add_argument("--com-height", type=float, default=None, help="LIP: CoM height [m] (default: the robot's)")
    ap.add_argument("--mass", type=float, default=None, help="LIP: mass [kg] (default: the robot's)")
    ap.add_argument("--virtual-foot", type=float, nargs=2, default=None, metavar=("LENGTH", "WIDTH"),
                    help="[m] (default: the robot's, 10 x 6 cm on toro); must fit inside the robot's sole")
    ap.add_argument("--k-xi", type=float, default=None, help="DCM gain K_xi [1/s] (default: the robot's, 3)")
    ap.add_argument("--params", default=None, help="JSON of tuned parameters (from experiments.tune)")
    ap.add_argument("--replan", type=float, default=None,
                    help="share in [0, 1] of each footstep adjustment that also moves the later footsteps "
                         "(GeneratorParams.replan; default 0, the paper: the rest of the plan stays put)")
    ap.add_argument("--stumble", type=int, choices=(0, 1), default=None,
                    help="stumble recovery, eqs. (27)/(28), during the sweep: 1 on, 0 off (default: the "
                         "backend's, on for the LIP as in the paper's generator, off for the walking MJX "
                         "robot, whose sweeps in docs/ ran without it)")
    ap.add_argument("--mjx-standing", action="store_true",
                    help="MJX backend: push the standing robot instead of the walking one")
    ap.add_argument("--no-progress", action="store_true")
    return ap


def lip_params_from_args(a):
    """LipParams of the sweep (``a`` resolved by :func:`experiments.robot_args.resolve`)."""
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import LipParams
    from dcmjax.walk_params import virtual_foot

    limits = d.StepLimits(*a.step_limits)
    gen = d.GeneratorParams(
        gait=d.Gait(t_ss=a.t_ss, t_ds=a.t_ds, com_height=a.com_height),
        foot=d.FootShape.rectangle(*a.virtual_foot),
        limits=limits,
        k_xi=np.full(3, float(a.k_xi)),
    )
    if a.params:  # read by resolve (experiments.robot_args.params_record)
        tuned = a.params["values"]
        gen = gen._replace(foot=virtual_foot(tuned), k_xi=np.full(3, float(tuned["k_xi"])))
        if "replan" in tuned:  # tuned on a re-planning walk
            gen = gen._replace(replan=float(tuned["replan"]))
    gen = gen._replace(timing_limits=timing_limits_from_args(a))
    if a.stumble is not None:
        gen = gen._replace(stumble=float(a.stumble))
    if a.replan is not None:
        gen = gen._replace(replan=float(a.replan))
    return LipParams(gen=gen, mass=a.mass, real_foot=d.FootShape.rectangle(*a.sole),
                     leg_reach=0.6 * a.com_height / 0.9)


def timing_limits_from_args(a):
    """The :class:`dcmjax.TimingLimits` of ``--timing-limits`` (default: the library's)."""
    import dcmjax as d
    from dcmjax.timing import limits_from_option

    return limits_from_option(getattr(a, "timing_limits", None)) or d.TimingLimits()


TIMING = "ankle+step+timing"


def sweep_config(a, strategies):
    """The SweepConfig of the options ``a`` (fills the device-dependent defaults in ``a``)."""
    import jax

    from dcmjax.sweep import SweepConfig

    on_cpu = jax.default_backend() == "cpu"
    if a.coarse_group is None:
        a.coarse_group = 4 if on_cpu else 0
    a.refine = a.refine or ("bisect" if on_cpu else "dense")
    a.one_shape = (not on_cpu) if a.one_shape is None else a.one_shape
    if a.chunk is None:
        n_times = len(getattr(a, "push_times_list", None) or [0])
        n_coarse = n_times * len(strategies) * a.directions * (int(a.max_impulse / a.coarse_step + 1e-9) + 1)
        a.chunk = min(1 << max(4, (n_coarse - 1).bit_length()), 8192) if a.one_shape else 2048
    return SweepConfig(directions=a.directions, max_impulse=a.max_impulse, coarse_step=a.coarse_step,
                       resolution=a.resolution, strategies=strategies, chunk=a.chunk, coarse_group=a.coarse_group,
                       refine=a.refine)


def backend_class(a):
    """The sweep backend class that :func:`make_backend` builds for the options ``a``."""
    if a.backend == "lip":
        from dcmjax.sim import LipSweepBackend

        return LipSweepBackend
    if a.mjx_standing:
        from dcmjax.sim.mjx_humanoid import MjxSweepBackend

        return MjxSweepBackend
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    return MjxWalkSweepBackend


def make_backend(a, robot, push_times=None):
    """The sweep backend of the options ``a`` (ValueError naming the field)."""
    if getattr(a, "replan", None) is not None:
        from dcmjax.push import check_replan

        check_replan("replan", a.replan)
        if a.backend == "mjx" and a.mjx_standing:
            raise ValueError("replan: only on a walking robot (the standing robot has no plan to re-plan)")
    if a.backend == "lip":
        import jax

        from dcmjax.sim import LipSweepBackend
        from dcmjax.sim.common import level_piece

        strategies = [s.strip() for s in a.strategies.split(",") if s.strip()]
        timed = sum(s == TIMING for s in strategies)  # timed cells run in a program of their own
        cells = a.directions * max(timed, len(strategies) - timed) * len(push_times or [a.push_time])
        return LipSweepBackend(lip_params_from_args(a), step_length=a.step_length, width=a.step_limits[3],
                               push_step=a.push_step, push_time=a.push_time, duration=a.push_duration,
                               settle=a.settle, chunk=a.chunk, split_batches=False if a.pad_batches else None,
                               one_shape=a.one_shape, push_times=push_times,
                               piece=level_piece(max(cells, 1), jax.local_device_count()))
    if a.mjx_standing:
        from dcmjax.sim.mjx_humanoid import MjxSweepBackend

        return MjxSweepBackend.from_args(a, robot)
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    backend = MjxWalkSweepBackend.from_args(a, robot, push_times=push_times)
    if a.params:  # tuned parameters (experiments.tune, either backend): the virtual foot, K_xi, controller gains
        from dcmjax.tune_walk import apply_params, load_params_for

        backend.params = apply_params(backend.params, load_params_for(a.params, backend.h))
    if a.replan is not None:
        backend.params = backend.params._replace(gen=backend.params.gen._replace(replan=float(a.replan)))
    return backend


def main(argv=None):
    a = parse(argv)
    enable_compilation_cache()  # before jax's first compilation (and dcmjax's import)
    start_device(with_mujoco=a.backend == "mjx", deterministic=a.deterministic)
    from dcmjax.sweep import run_sweep, write_results

    strategies = tuple(s.strip() for s in a.strategies.split(",") if s.strip())
    cfg = sweep_config(a, strategies)
    try:
        cfg.validate()
        if a.stumble is not None and a.backend == "mjx" and a.mjx_standing:
            raise ValueError("stumble: the standing robot (--mjx-standing) takes no steps")
        if a.settle <= a.push_duration:
            raise ValueError(f"settle: must exceed the push duration {a.push_duration}, got {a.settle}")
        robot = resolve(a, default_robot="toro" if a.backend == "mjx" else None)
    except ValueError as e:
        sys.exit(f"error: {e}")
    t0 = time.perf_counter()
    try:
        timing_limits_from_args(a)
        if TIMING in strategies and not getattr(backend_class(a), "supports_timing", False):
            raise ValueError(f"strategies: {TIMING} needs a backend with step-timing adaptation (the LIP or the "
                             f"walking MJX backend); "
                             f"{backend_class(a).__name__} has none yet")
        backend = make_backend(a, robot)
    except ValueError as e:
        sys.exit(f"error: {e}")
    progress = None
    if not a.no_progress:
        from tqdm import tqdm

        progress = lambda total: tqdm(total=total, desc=f"{a.backend} sweep", unit="pass")
    extra = {k: v for k, v in vars(a).items()
             if k not in ("out", "no_progress", "chunk", "coarse_group", "pad_batches", "robot", "mjcf", "refine",
                          "one_shape", "rollout_plan")}
    extra = {k: list(v) if isinstance(v, tuple) else v for k, v in extra.items()}
    drop_unset_options(extra, a)
    dtype = record_precision(extra)
    extra["robot"] = robot.describe() if robot is not None else {"name": "paper"}
    timed = TimedBackend(backend)
    t_setup = time.perf_counter() - t0
    # the LIP capturability bounds (a walking robot pushed in single support) are computed in a
    # thread while the sweep's rollouts run on the device(s); where the backend says when its
    # programs are traced (the staged MJX rollouts), after that: tracing is Python's serial
    # work, which the bounds' own tracing and the plot's imports would slow down (the GIL)
    traced = getattr(backend, "traced", None)
    with ThreadPoolExecutor(1) as pool:
        bounds = pool.submit(after(traced, cached_bounds), a, cfg.directions_deg(), TIMING in strategies)
        pool.submit(preload_plotting)  # after the bounds, while the rollouts still run
        try:
            res = run_sweep(cfg, timed, a.out, progress, fingerprint={"backend_config": extra})
        finally:  # every cell resumed (no call), or a failed one: the bounds need not wait
            if traced is not None:
                traced.set()
        bound, bound_timing = bounds.result()
    timing = dict(timed.summary(), setup_s=t_setup, **getattr(backend, "prefix_summary", dict)())
    doc = write_results(a.out, cfg, res, bound, {**extra, "dtype": dtype, "timing": timing},
                        extra_bounds=None if bound_timing is None else {"bound_timing_ns": bound_timing})
    from dcmjax.plot import polar_plot

    polar_plot(os.path.join(a.out, "polar.png"), cfg.directions_deg(), {s: res[s] for s in strategies}, bound,
               title=f"Max recoverable push [N s], {a.backend.upper()} backend"
               + (f", {robot.name}" if robot is not None and robot.name != "toro" else "")
               + (f"\nre-planning walk (replan {a.replan:g})" if a.replan else ""), bound_timing=bound_timing)
    wall = time.perf_counter() - t0
    print(f"\nwall time {wall:.1f} s (set-up {t_setup:.1f} s; {timed.describe()}{prefix_note(timing)}); "
          f"wrote {a.out}/results.json, results.csv, polar.png")
    w = max(11, *(len(s) for s in strategies))
    print(f"{'dir [deg]':>9} " + " ".join(f"{s:>{w}}" for s in strategies) + f" {'bound':>8}"
          + (f" {'bound_timing':>12}" if bound_timing is not None else ""))
    for k, dd in enumerate(doc["directions_deg"]):
        if dd % 45 == 0:
            vals = " ".join(f"{doc['max_push_ns'][s][k]:{w}.1f}" for s in strategies)
            b = f"{doc['bound_ns'][k]:8.1f}" if doc["bound_ns"] else ""
            bt = f" {doc['bound_timing_ns'][k]:12.1f}" if bound_timing is not None else ""
            print(f"{dd:9.0f} {vals} {b}{bt}")
    return doc


class TimedBackend:
    """Wraps a sweep backend and times each batched call: the first call carries the
    compilation, so it is reported apart from the rest."""

    def __init__(self, inner):
        self.inner, self.calls = inner, []

    def evaluate(self, *cols):
        t = time.perf_counter()
        out = self.inner.evaluate(*cols)
        self.calls.append((len(cols[0]), time.perf_counter() - t))
        return out

    def summary(self) -> dict:
        if not self.calls:
            return {"calls": 0}
        (n0, t0), rest = self.calls[0], self.calls[1:]
        n_rest, t_rest = sum(n for n, _ in rest), sum(t for _, t in rest)
        rate = n_rest / t_rest if t_rest > 0 else None
        compile_est = t0 - n0 / rate if rate else None
        return {"calls": len(self.calls), "rollouts": n0 + n_rest, "first_call_s": t0, "first_call_rollouts": n0,
                "later_calls_s": t_rest, "later_rollouts": n_rest, "later_rollouts_per_s": rate,
                "compile_estimate_s": compile_est}

    def describe(self) -> str:
        s = self.summary()
        if not s["calls"]:
            return "no rollouts: every cell resumed"
        txt = f"{s['calls']} calls, {s['rollouts']} rollouts; first call {s['first_call_s']:.1f} s"
        if s["later_rollouts_per_s"]:
            est = s["compile_estimate_s"]
            # the estimate assumes the first call's rollouts cost what the later ones did: only
            # meaningful with one batch shape (--one-shape); otherwise it may even come out < 0
            txt += ((f" (compilation about {est:.1f} s)" if est > 0 else "") +
                    f", later calls {s['later_calls_s']:.1f} s at {s['later_rollouts_per_s']:.0f} rollouts/s")
        return txt


def enable_compilation_cache():
    """Keep compiled rollouts on disk (~/.cache/dcmjax/jax) so a second run skips compiling."""
    import jax

    path = os.environ.get("DCMJAX_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "dcmjax", "jax"))
    try:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.25)
    except Exception:  # an older jax without the persistent cache: compile as usual
        pass


def prefix_note(timing: dict) -> str:
    """What the kept push-free prefixes of the staged MJX rollouts saved, for the wall-time line."""
    note = (f"; later calls started from the push-free prefix the first kept, {timing['prefix_ticks_skipped']} "
            f"ticks skipped" if timing.get("prefix_ticks_skipped") else "")
    return note + (f"; {timing['prefix_refused']} prefix(es) refused (rows disagreed)"
                   if timing.get("prefix_refused") else "")


def after(event, fn):
    """``fn``, to run once ``event`` is set (None: at once)."""
    if event is None:
        return fn

    @functools.wraps(fn)
    def run(*args):
        event.wait()
        return fn(*args)
    return run


def preload_plotting():
    """Import what the polar plot needs (about 0.5 s of a whole LIP sweep), off the main thread."""
    import matplotlib.backends.backend_agg  # noqa: F401
    import matplotlib.figure  # noqa: F401
    import matplotlib.projections.polar  # noqa: F401


def drop_unset_options(extra: dict, a) -> None:
    """Leave options out of a sweep's fingerprint where they are unset (``--replan``) or off
    (``--deterministic``): results made before an option existed keep resuming."""
    if a.replan is None:
        extra.pop("replan", None)
    if not getattr(a, "deterministic", False):
        extra.pop("deterministic", None)


def record_precision(extra: dict, x64: bool | None = None) -> str:
    """The rollouts' precision (``x64``: JAX's ``jax_enable_x64`` if None), put into a sweep's
    fingerprint when it is float64: a walking robot's float32 and float64 rollouts part near
    its boundary (single directions by a few N s), so their cells must not resume into each
    other. float32, the default, stays out: results made before keep resuming. Returns
    'float32' or 'float64' (every results.json records it)."""
    import jax

    x64 = bool(jax.config.jax_enable_x64) if x64 is None else bool(x64)
    if x64:
        extra["dtype"] = "float64"
    return "float64" if x64 else "float32"


def cached_bounds(a, directions_deg, with_timing: bool):
    """:func:`sweep_bounds`, kept on disk with the exported rollouts (``dcmjax.aot``) and
    keyed by every option: a warm sweep reads them instead of running their many small
    operations beside its first call."""
    from dcmjax.aot import cached_result, value_digest

    options = repr(sorted((k, v) for k, v in vars(a).items() if k not in ("out", "no_progress")))
    return cached_result(lambda d, w: sweep_bounds(a, d, bool(w)), (np.asarray(directions_deg, float), with_timing),
                         value_digest(options), "bounds", host=True)


def sweep_bounds(a, directions_deg, with_timing: bool):
    """``(bound, bound_timing)`` drawn on the sweep: None for the standing MJX robot;
    ``bound_timing`` only ``with_timing``."""
    import jax

    if a.backend == "mjx" and a.mjx_standing:
        return None, None
    # on the host's CPU: on a GPU each of these small eager ops would first compile a kernel
    # (seconds in all, in the cold sweep's critical path); the device is the thread's own setting
    with jax.default_device(jax.local_devices(backend="cpu")[0]):
        bound = backend_bound(a, directions_deg)
        return bound, (backend_bound_timing(a, directions_deg) if with_timing else None)


def backend_bound(a, directions_deg):
    """The analytic LIP capturability bound (dcmjax.capture) for the same mass, foot,
    step limits and timing as the sweep."""
    from dcmjax import capture

    import dcmjax as d

    return np.asarray(capture.sweep_bound(directions_deg, mass=a.mass, com_height=a.com_height, t_ss=a.t_ss,
                                          t_ds=a.t_ds, push_start=a.push_time, push_duration=a.push_duration,
                                          limits=d.StepLimits(*a.step_limits), foot_length=a.sole[0],
                                          foot_width=a.sole[1], step_length=a.step_length, width=a.step_limits[3]))


def backend_bound_timing(a, directions_deg):
    """The capturability bound with the step timing free in ``--timing-limits``
    (:func:`dcmjax.capture.sweep_bound_timing`), same setting as :func:`backend_bound`."""
    from dcmjax import capture

    import dcmjax as d

    return np.asarray(capture.sweep_bound_timing(directions_deg, timing_limits_from_args(a), mass=a.mass,
                                                 com_height=a.com_height, t_ss=a.t_ss, t_ds=a.t_ds,
                                                 push_start=a.push_time, push_duration=a.push_duration,
                                                 limits=d.StepLimits(*a.step_limits), foot_length=a.sole[0],
                                                 foot_width=a.sole[1], step_length=a.step_length,
                                                 width=a.step_limits[3]))


if __name__ == "__main__":
    main()
    exit_now()  # the runtime's teardown would add 0.9-1.7 s on a GPU (experiments.startup)
