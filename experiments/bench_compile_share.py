"""How much of the walking sweep's program is the physics: the compilation of the sweep's
rollout (``MjxWalkSweepBackend``: generator, task-space controller, push, fall detection and
``mjx.step``, vmapped) against a scan of ``mjx.step`` alone over the same ticks, model and
batch, in one run, on this process's default device.

    python -m experiments.bench_compile_share [--robot toro] [--batch 8]

Prints for each program the trace time, its StableHLO operations, the compilation time and
the compiled program's fusions, and the physics-only share of each. It turns on no
persistent compilation cache (the sweeps' ``DCMJAX_JAX_CACHE``), so each program is traced
and compiled cold. On the CPU the share is a proxy for the GPU's: XLA's GPU compiler runs
other passes, but both grow with the program.
"""

from __future__ import annotations

import argparse
import re
import sys
import time

from experiments.robot_args import add_robot_args, load


def program_stats(jitted, *args) -> dict:
    """Trace and compile ``jitted`` on ``args``: trace_s, stablehlo_ops, compile_s, fusions."""
    t0 = time.perf_counter()
    lowered = jitted.lower(*args)
    t1 = time.perf_counter()
    ops = lowered.as_text().count("stablehlo.")
    compiled = lowered.compile()
    t2 = time.perf_counter()
    fusions = len(re.findall(r"\bfusion\(", compiled.as_text()))
    return {"trace_s": t1 - t0, "stablehlo_ops": ops, "compile_s": t2 - t1, "fusions": fusions}


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_robot_args(ap)
    ap.add_argument("--batch", type=int, default=8, help="rollouts in the vmapped batch (default 8)")
    a = ap.parse_args(argv)
    if a.batch < 1:
        raise ValueError(f"batch: must be >= 1, got {a.batch}")
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    b = MjxWalkSweepBackend(robot=load(a))
    dt = b.d0.qpos.dtype
    n = a.batch
    cells = (b.params, jnp.ones(n, dt), jnp.zeros(n, dt), jnp.full(n, 10.0, dt), jnp.full(n, float(b.t_push), dt))
    sweep = jax.jit(jax.vmap(b._one, in_axes=(None, 0, 0, 0, 0)))

    def physics_only(d0):
        d, _ = jax.lax.scan(lambda d, k: (mjx.step(b.h.mx, d), None), d0, jnp.arange(b.n_ticks))
        return d.qpos

    d0 = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (n,) + x.shape), b.d0)
    out = {"robot": b.h.name, "batch": n, "ticks": b.n_ticks, "device": jax.devices()[0].device_kind,
           "sweep_rollout": program_stats(sweep, *cells), "physics_only": program_stats(jax.jit(jax.vmap(physics_only)), d0)}
    full, phys = out["sweep_rollout"], out["physics_only"]
    print(f"{out['robot']}, batch {n}, {b.n_ticks} ticks, {out['device']}")
    print(f"{'program':<16}{'trace [s]':>10}{'StableHLO ops':>15}{'compile [s]':>13}{'fusions':>9}")
    for name, s in (("sweep rollout", full), ("mjx.step only", phys)):
        print(f"{name:<16}{s['trace_s']:>10.1f}{s['stablehlo_ops']:>15d}{s['compile_s']:>13.1f}{s['fusions']:>9d}")
    share = {k: phys[k] / full[k] for k in ("stablehlo_ops", "compile_s", "fusions")}
    out["physics_share"] = share
    print("physics share: " + ", ".join(f"{k} {100 * v:.0f} %" for k, v in share.items()))
    return out


if __name__ == "__main__":
    try:
        main()
    except ValueError as e:
        sys.exit(f"error: {e}")
