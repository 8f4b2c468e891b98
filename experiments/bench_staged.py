"""The walking MJX rollout's plans side by side (``dcmjax.sim.staged``): one scan program
against the tick cut into programs compiled in threads, in one process on this process's
default device: each plan's first call (trace, compilation, one run; no persistent
compilation cache, so cold) and a warm call, per tick and as a ratio to the scan.

    python -m experiments.bench_staged [--robot toro] [--batch 432] [--plans scan,staged4,...]

Plans: ``scan``; ``staged4`` (the default cut: controller | kinematics | rest of position +
velocity | solver + integrator + bookkeeping); ``staged7`` (a program per stage);
``staged3`` (controller | position | the rest); ``staged2`` (controller | the rest);
``staged7-leaves`` (seven programs, the state passed as its leaves, not packed).
"""

from __future__ import annotations

import argparse
import sys
import time

from dcmjax.sim.staged import DEFAULT_GROUPS
from experiments.robot_args import add_robot_args, load

PLANS = {"scan": None, "staged4": (DEFAULT_GROUPS, True), "staged7": (None, True), "staged3": ((1, 2, 4), True),
         "staged2": ((1, 6), True), "staged7-leaves": ((1,) * 7, False)}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_robot_args(ap)
    ap.add_argument("--batch", type=int, default=432, help="rollouts a call (default 432, the GPU Fig. 5 sweep's)")
    ap.add_argument("--settle", type=float, default=0.5, help="simulated time after the push start [s] (default 0.5)")
    ap.add_argument("--plans", default="scan,staged4,staged7,staged3,staged2,staged7-leaves",
                    help=f"comma list of: {', '.join(PLANS)}")
    a = ap.parse_args(argv)
    plans = [p.strip() for p in a.plans.split(",") if p.strip()]
    bad = [p for p in plans if p not in PLANS]
    if bad or not plans:
        raise ValueError(f"plans: each one of {', '.join(PLANS)}, got {a.plans!r}")
    if a.batch < 1:
        raise ValueError(f"batch: must be >= 1, got {a.batch}")
    import jax
    import numpy as np

    from dcmjax.aot import to_device
    from dcmjax.sim import staged
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    rng = np.random.default_rng(0)
    n = a.batch
    out = {"batch": n, "device": jax.devices()[0].device_kind, "plans": {}}
    print(f"batch {n}, {out['device']}")
    for name in plans:
        b = MjxWalkSweepBackend(robot=load(a), settle=a.settle, rollout_plan="scan" if name == "scan" else "staged")
        dtype = b.d0.qpos.dtype
        cells = to_device((np.ones(n), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, 40, n), np.full(n, b.t_push)),
                          dtype)
        if PLANS[name] is not None:
            groups, pack = PLANS[name]
            b._run = staged.StagedBatch(b._run.program, staged.physics_stages(b.h.mx), b.n_ticks, b._run.mesh, None,
                                        name, groups=groups, pack=pack)
        params = to_device(b.params, dtype)
        t0 = time.perf_counter()
        jax.block_until_ready(b._run(params, *cells))
        t1 = time.perf_counter()
        r = jax.block_until_ready(b._run(params, *cells))
        t2 = time.perf_counter()
        out["plans"][name] = {"first_s": t1 - t0, "warm_s": t2 - t1, "tick_ms": 1e3 * (t2 - t1) / b.n_ticks,
                              "fallen": int(np.sum(np.asarray(r.fallen)))}
    base = out["plans"].get("scan")
    print(f"{'plan':<16}{'first call [s]':>15}{'warm [s]':>10}{'ms/tick':>9}{'first / scan':>14}{'tick / scan':>13}")
    for name, p in out["plans"].items():
        ratio = (f"{p['first_s'] / base['first_s']:>14.2f}{p['tick_ms'] / base['tick_ms']:>13.2f}" if base else "")
        print(f"{name:<16}{p['first_s']:>15.2f}{p['warm_s']:>10.2f}{p['tick_ms']:>9.3f}{ratio}")
    return out


if __name__ == "__main__":
    try:
        main()
    except ValueError as e:
        sys.exit(f"error: {e}")
