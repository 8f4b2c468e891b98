"""Maximum recoverable push per direction, ankle strategy alone vs ankle + stepping (Fig. 5).

    python -m experiments.fig5_polar_sweep --backend lip --directions 36 --out out/fig5

Writes DIR/results.json, DIR/results.csv, DIR/polar.png and DIR/cells.jsonl (every
evaluated rollout; a killed sweep restarted with the same options resumes from it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", choices=["lip", "mjx"], default="lip")
    ap.add_argument("--directions", type=int, default=36, help="number of push directions over 360 deg")
    ap.add_argument("--out", default="out/fig5", help="output folder")
    ap.add_argument("--resolution", type=float, default=1.0, help="final impulse resolution [N s]")
    ap.add_argument("--coarse-step", type=float, default=8.0, help="coarse impulse grid step [N s]")
    ap.add_argument("--max-impulse", type=float, default=80.0, help="largest impulse tried [N s]")
    ap.add_argument("--strategies", default="ankle,ankle+step", help="comma list of: ankle, ankle+step")
    ap.add_argument("--chunk", type=int, default=2048, help="rollouts per batched call")
    ap.add_argument("--coarse-group", type=int, default=None,
                    help="coarse levels per pass, 0 = all in one pass (same result; default: 4 on a CPU, 0 otherwise)")
    ap.add_argument("--pad-batches", action="store_true",
                    help="pad each batch up to one power of two (the GPU default) instead of cutting it into several")
    ap.add_argument("--settle", type=float, default=3.0, help="simulated time after the push start [s]")
    ap.add_argument("--push-step", type=int, default=3, help="index of the right-stance step pushed (odd)")
    ap.add_argument("--push-time", type=float, default=0.05, help="push start into the single support [s]")
    ap.add_argument("--push-duration", type=float, default=0.1, help="push duration [s]")
    ap.add_argument("--t-ss", type=float, default=0.5)
    ap.add_argument("--t-ds", type=float, default=0.1)
    ap.add_argument("--com-height", type=float, default=0.9)
    ap.add_argument("--mass", type=float, default=76.0)
    ap.add_argument("--virtual-foot", type=float, nargs=2, default=(0.10, 0.06), metavar=("LENGTH", "WIDTH"))
    ap.add_argument("--k-xi", type=float, default=3.0, help="DCM gain K_xi [1/s]")
    ap.add_argument("--params", default=None, help="JSON of tuned parameters (from experiments.tune)")
    ap.add_argument("--mjx-standing", action="store_true",
                    help="MJX backend: push the standing robot instead of the walking one")
    ap.add_argument("--no-progress", action="store_true")
    return ap.parse_args(argv)


def lip_params_from_args(a):
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import LipParams

    gen = d.GeneratorParams(
        gait=d.Gait(t_ss=a.t_ss, t_ds=a.t_ds, com_height=a.com_height),
        foot=d.FootShape.rectangle(*a.virtual_foot),
        k_xi=jnp.full(3, a.k_xi),
    )
    if a.params:
        import json

        tuned = json.load(open(a.params))["params"]
        gen = gen._replace(foot=d.FootShape.rectangle(tuned["foot_length"], tuned["foot_width"]),
                           k_xi=jnp.asarray(tuned["k_xi"]) * jnp.ones(3))
    return LipParams(gen=gen, mass=a.mass)


def main(argv=None):
    a = parse(argv)
    from dcmjax.sweep import SweepConfig, run_sweep, write_results

    strategies = tuple(s.strip() for s in a.strategies.split(",") if s.strip())
    if a.coarse_group is None:
        import jax

        a.coarse_group = 4 if jax.default_backend() == "cpu" else 0
    cfg = SweepConfig(directions=a.directions, max_impulse=a.max_impulse, coarse_step=a.coarse_step,
                      resolution=a.resolution, strategies=strategies, chunk=a.chunk, coarse_group=a.coarse_group)
    try:
        cfg.validate()
        if a.settle <= a.push_duration:
            raise ValueError(f"settle: must exceed the push duration {a.push_duration}, got {a.settle}")
    except ValueError as e:
        sys.exit(f"error: {e}")
    t0 = time.perf_counter()
    enable_compilation_cache()
    if a.backend == "lip":
        from dcmjax.sim import LipSweepBackend

        params = lip_params_from_args(a)
        try:
            backend = LipSweepBackend(params, push_step=a.push_step, push_time=a.push_time, duration=a.push_duration,
                                      settle=a.settle, chunk=a.chunk, split_batches=False if a.pad_batches else None)
        except ValueError as e:
            sys.exit(f"error: {e}")
    else:
        if a.mjx_standing:
            from dcmjax.sim.mjx_humanoid import MjxSweepBackend
        else:
            from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend as MjxSweepBackend
        try:
            backend = MjxSweepBackend.from_args(a)
        except ValueError as e:
            sys.exit(f"error: {e}")
    progress = None
    if not a.no_progress:
        from tqdm import tqdm

        progress = lambda total: tqdm(total=total, desc=f"{a.backend} sweep", unit="rollout", smoothing=0.1)
    extra = {k: v for k, v in vars(a).items() if k not in ("out", "no_progress", "chunk", "coarse_group", "pad_batches")}
    extra["virtual_foot"] = list(a.virtual_foot)
    res = run_sweep(cfg, backend, a.out, progress, fingerprint={"backend_config": extra})
    # the LIP capturability bound is for a walking robot pushed in single support
    bound = None if (a.backend == "mjx" and a.mjx_standing) else backend_bound(a, cfg.directions_deg())
    doc = write_results(a.out, cfg, res, bound, extra)
    from dcmjax.plot import polar_plot

    polar_plot(os.path.join(a.out, "polar.png"), cfg.directions_deg(), {s: res[s] for s in strategies}, bound,
               title=f"Max recoverable push [N s], {a.backend.upper()} backend")
    wall = time.perf_counter() - t0
    print(f"\nwall time {wall:.1f} s; wrote {a.out}/results.json, results.csv, polar.png")
    print(f"{'dir [deg]':>9} " + " ".join(f"{s:>11}" for s in strategies) + f" {'bound':>8}")
    for k, dd in enumerate(doc["directions_deg"]):
        if dd % 45 == 0:
            vals = " ".join(f"{doc['max_push_ns'][s][k]:11.1f}" for s in strategies)
            b = f"{doc['bound_ns'][k]:8.1f}" if doc["bound_ns"] else ""
            print(f"{dd:9.0f} {vals} {b}")
    return doc


def enable_compilation_cache():
    """Keep compiled rollouts on disk (~/.cache/dcmjax/jax) so a second run skips compiling."""
    import jax

    path = os.environ.get("DCMJAX_JAX_CACHE", os.path.join(os.path.expanduser("~"), ".cache", "dcmjax", "jax"))
    try:
        jax.config.update("jax_compilation_cache_dir", path)
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    except Exception:  # an older jax without the persistent cache: compile as usual
        pass


def backend_bound(a, directions_deg):
    """The analytic LIP capturability bound (dcmjax.capture) for the same mass, foot,
    step limits and timing as the sweep."""
    from dcmjax import capture

    return np.asarray(capture.sweep_bound(directions_deg, mass=a.mass, com_height=a.com_height, t_ss=a.t_ss,
                                          t_ds=a.t_ds, push_start=a.push_time, push_duration=a.push_duration))


if __name__ == "__main__":
    main()
