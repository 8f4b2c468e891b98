"""Sweep throughput sharded over 1, 2, 4, 8 local devices (those available), in one run.

For each device count n the same batch of push cells (``--batch`` rollouts, a multiple
of 8) is evaluated by ``dcmjax.shard.shard_batch`` over a mesh of the first n local
devices; prints rollouts/s and the scaling efficiency (throughput / (n x throughput on
one device)), and checks the recovered flags equal the one-device run.

    python -m experiments.bench_shard --backend lip          # LIP walking sweep backend
    python -m experiments.bench_shard --backend mjx          # the walking MJX humanoid (MjxWalkSweepBackend)
    python -m experiments.bench_shard --quick                # small CPU smoke run
    XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m experiments.bench_shard --quick
"""

from __future__ import annotations

import argparse
import json
import time

import jax
import numpy as np

from dcmjax import shard


def parse(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--backend", choices=["lip", "mjx"], default="lip")
    ap.add_argument("--batch", type=int, default=None, help="rollouts per call (default: lip 16384, mjx 4096; quick 64)")
    ap.add_argument("--settle", type=float, default=None, help="simulated seconds after the push (default 3; quick 0.3)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--quick", action="store_true", help="small batch and short rollouts (CPU smoke run)")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    return ap.parse_args(argv)


def make_runner(backend: str, settle: float, batch: int):
    """(fn(mesh) -> ShardedBatch, args for it) for one fixed batch of cells."""
    rng = np.random.default_rng(0)
    dirs = rng.uniform(0, 2 * np.pi, batch)
    if backend == "lip":
        from dcmjax.sim import LipSweepBackend

        b = LipSweepBackend(settle=settle, chunk=batch)
        st = rng.integers(0, 2, batch).astype(float)
        imp = rng.uniform(0, 60, batch)
        args = (b.params, *(np.asarray(a, b.dtype) for a in (st, dirs, imp, np.full(batch, b.t_push))))
        axes = (None, 0, 0, 0, 0)
        return (lambda mesh: shard.shard_batch(jax.vmap(b._one, in_axes=axes), mesh, in_axes=axes)), args
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    b = MjxWalkSweepBackend(settle=settle, chunk=batch, rollout_plan="scan")  # it shards b._one, the scan
    dtype = b.d0.qpos.dtype
    args = (b.params, *(np.asarray(a, dtype) for a in (rng.integers(0, 2, batch), dirs, rng.uniform(0, 40, batch),
                                                       np.full(batch, b.t_push))))
    axes = (None, 0, 0, 0, 0)
    return (lambda mesh: shard.shard_batch(jax.vmap(b._one, in_axes=axes), mesh, in_axes=axes)), args


def main(argv=None):
    a = parse(argv)
    backend = a.backend
    if backend == "mjx":
        try:
            import dcmjax.sim.mjx_humanoid  # noqa: F401
        except Exception as e:  # mujoco / mjx missing
            print(f"mjx backend unavailable ({e!r}); using lip")
            backend = "lip"
    batch = a.batch or (64 if a.quick else {"lip": 16384, "mjx": 4096}[backend])
    batch = shard.round_up(batch, 8)
    settle = a.settle or (0.3 if a.quick else 3.0)
    devices = jax.local_devices()
    counts = [n for n in (1, 2, 4, 8) if n <= len(devices)]
    print(f"backend {backend}, batch {batch}, settle {settle} s, devices {len(devices)} x {devices[0].device_kind}")
    build, args = make_runner(backend, settle, batch)
    rows, ref = [], None
    for n in counts:
        f = build(shard.batch_mesh(devices[:n]))
        t0 = time.perf_counter()
        out = jax.block_until_ready(f(*args))
        first = time.perf_counter() - t0
        best = np.inf
        for _ in range(a.repeats):
            t0 = time.perf_counter()
            out = jax.block_until_ready(f(*args))
            best = min(best, time.perf_counter() - t0)
        rec = np.asarray(out.recovered) if hasattr(out, "recovered") else ~np.asarray(out.fallen)
        ref = rec if ref is None else ref
        rate = batch / best
        base = rows[0]["rollouts_per_s"] if rows else rate
        row = {"devices": n, "seconds": best, "first_call_s": first, "rollouts_per_s": rate,
               "speedup": rate / base, "efficiency": rate / (n * base), "same_as_1": bool(np.array_equal(rec, ref)),
               "recovered_frac": float(rec.mean())}
        rows.append(row)
        print(f"{n} device(s): {rate:12.1f} rollouts/s  ({best:.3f} s per batch, first call {first:.1f} s)  "
              f"speedup {row['speedup']:.2f}  efficiency {100 * row['efficiency']:.0f}%  same flags as 1: {row['same_as_1']}")
    if a.out:
        with open(a.out, "w") as fh:
            json.dump({"backend": backend, "batch": batch, "settle": settle, "device_kind": devices[0].device_kind,
                       "rows": rows}, fh, indent=1)
    return rows


if __name__ == "__main__":
    main()
