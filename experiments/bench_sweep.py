"""Benchmark of the LIP push sweep on the CPU: rollout throughput and the Fig. 5 sweep's wall time.

    python -m experiments.bench_sweep            # full run (a few minutes on 2 cores)
    python -m experiments.bench_sweep --quick    # smoke test (batch 1 and 1e2, short horizon, 4-direction sweep)

Everything printed is measured in this run (``time.perf_counter``, ``block_until_ready``):

1. the wall time of the default Fig. 5 sweep (36 directions, ankle and ankle + stepping,
   1 N s resolution): ``experiments.fig5_polar_sweep.main`` run in-process, first with an
   empty persistent compilation cache (``DCMJAX_JAX_CACHE`` set to a fresh temporary
   folder: *cold*, compilation included), then again with the same folder (*warm*: the
   compiled programs come from that cache; tracing is not cached). Each run writes to a
   fresh output folder, so the second does not resume the first's ``cells.jsonl``.
   Goal: 10 s on 2 CPU cores.
2. LIP rollout throughput in robot-ticks per second (one tick = one 1 kHz control step of
   one robot: generator tick, VRP cap, exact LIP flow, swing foot, fall check) at batch 1,
   1e2 and 1e4, using ``LipSweepBackend``'s compiled ``jit(vmap(lip_rollout))`` branched
   from the push-free prefix state, a fixed horizon, float32. Compile time (first call
   minus one run) is reported separately. Beside it, and interleaved with it, a trivial
   baseline: ``jit(vmap)`` of a 3-float ``lax.scan`` over the same batch and horizon; the
   ratio LIP / baseline makes numbers from a noisy shared machine comparable.

The sweep runs first: the tick benchmark compiles programs of its own (other horizon
and batch sizes) that cannot serve the sweep, but nothing compiled earlier can
then have warmed the "cold" sweep either.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import sys
import tempfile
import time

GOAL_SWEEP_S = 10.0


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="batch 1 and 1e2, short horizon, 4-direction sweep")
    p.add_argument("--horizon", type=int, default=None, help="ticks per rollout (default 300, --quick 150)")
    p.add_argument("--no-sweep", action="store_true", help="skip the Fig. 5 sweep timing")
    p.add_argument("--min-time", type=float, default=None, help="seconds spent timing each batch size")
    return p.parse_args(argv)


def _set_cache(path):
    """Point JAX's persistent compilation cache at ``path`` (as fig5_polar_sweep does) and
    drop any cache object JAX may already hold, so the new folder is used."""
    import jax

    os.environ["DCMJAX_JAX_CACHE"] = path
    jax.config.update("jax_compilation_cache_dir", path)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 1.0)
    try:
        from jax._src import compilation_cache as cc

        cc.reset_cache()
    except Exception:
        pass


def _cache_entries(path):
    return sum(len(files) for _, _, files in os.walk(path))


def time_sweep(directions: int, cache_dir: str, out_root: str, label: str, extra=()):
    """Run the Fig. 5 sweep in-process; returns (wall seconds, returned doc, captured stdout)."""
    from experiments import fig5_polar_sweep

    out = os.path.join(out_root, label)
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        doc = fig5_polar_sweep.main(["--directions", str(directions), "--out", out, "--no-progress", *extra])
    wall = time.perf_counter() - t0
    return wall, doc, buf.getvalue()


def _interleaved(cases: dict, min_time: float, min_reps: int):
    """Median time [s] per case, calls interleaved round-robin so load spikes hit all alike."""
    import jax
    import numpy as np

    ts = {k: [] for k in cases}
    t_start = time.perf_counter()
    while min(len(v) for v in ts.values()) < min_reps or time.perf_counter() - t_start < min_time:
        for k, (fn, args) in cases.items():
            t0 = time.perf_counter()
            jax.block_until_ready(fn(*args))
            ts[k].append(time.perf_counter() - t0)
        if min(len(v) for v in ts.values()) >= 10_000:
            break
    return {k: (float(np.median(v)), len(v)) for k, v in ts.items()}


def tick_rates(batches, horizon: int, min_time: float):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from dcmjax.sim import LipSweepBackend

    dt = 1e-3
    t0 = time.perf_counter()
    backend = LipSweepBackend(settle=horizon * dt, chunk=max(batches))  # default Fig. 5 setting, float32
    t_prefix = time.perf_counter() - t0
    print(f"  prefix (push-free walk to t = {backend.t_push:.2f} s, {backend.k0} ticks, one robot) "
          f"compile + run: {t_prefix:.2f} s; horizon after it: {horizon} ticks ({horizon * dt:.2f} s, push of 0.1 s included)")
    dtype = backend.dtype

    @jax.jit
    def trivial(x):
        def one(x0):
            def body(c, _):
                return c * jnp.asarray(0.999, c.dtype) + jnp.asarray(0.001, c.dtype), None

            return jax.lax.scan(body, x0, None, length=horizon)[0]

        return jax.vmap(one)(x)

    rng = np.random.default_rng(0)
    rows = []
    for B in batches:
        stepping = jnp.asarray(np.arange(B) % 2, dtype)
        direc = jnp.asarray(rng.uniform(0, 2 * np.pi, B), dtype)
        imp = jnp.asarray(rng.uniform(0, 40, B), dtype)
        args = (backend.params, stepping, direc, imp)
        x = jnp.asarray(rng.standard_normal((B, 3)), dtype)
        t0 = time.perf_counter()
        r = jax.block_until_ready(backend._run(*args))
        first = time.perf_counter() - t0
        t0 = time.perf_counter()
        jax.block_until_ready(trivial(x))
        first_triv = time.perf_counter() - t0
        reps = 2 if B * horizon >= 1e6 else 5
        med = _interleaved({"lip": (backend._run, args), "trivial": (trivial, (x,))}, min_time, reps)
        t_lip, n_lip = med["lip"]
        t_triv, n_triv = med["trivial"]
        rate, rate_triv = B * horizon / t_lip, B * horizon / t_triv
        rows.append(dict(batch=B, compile=max(first - t_lip, 0.0), run=t_lip, reps=n_lip, rate=rate,
                         trivial_rate=rate_triv, trivial_compile=max(first_triv - t_triv, 0.0),
                         ratio=rate / rate_triv, fallen=float(np.mean(np.isfinite(np.asarray(r.t_fall))))))
    return rows


def main(argv=None):
    a = parse_args(argv)
    horizon = a.horizon or (150 if a.quick else 300)
    batches = [1, 100] if a.quick else [1, 100, 10_000]
    min_time = a.min_time if a.min_time is not None else (1.0 if a.quick else 3.0)
    directions = 4 if a.quick else 36

    root = tempfile.mkdtemp(prefix="dcmjax_bench_sweep_")
    cache = os.path.join(root, "jax_cache")
    os.makedirs(cache)
    _set_cache(cache)  # before anything is compiled in this process

    import jax

    try:
        n_aff = len(os.sched_getaffinity(0))
    except AttributeError:
        n_aff = os.cpu_count()
    print(f"jax {jax.__version__}, backend {jax.default_backend()}, devices {jax.devices()}; "
          f"os.cpu_count() = {os.cpu_count()}, usable CPUs (affinity) = {n_aff}; "
          f"x64 = {bool(jax.config.jax_enable_x64)}; python {sys.version.split()[0]}")

    if not a.no_sweep:
        print(f"\n1. Fig. 5 sweep: {directions} directions x 2 strategies, 1 N s resolution "
              f"(experiments.fig5_polar_sweep.main, in-process); cache {cache}")
        wall_cold, doc, log = time_sweep(directions, cache, root, "cold")
        with open(os.path.join(root, "cold", "cells.jsonl")) as f:
            n_cells = sum(1 for line in f if line.strip()) - 1  # minus the header line, if any
        n_cold = _cache_entries(cache)
        print(f"  cold (empty compilation cache): {wall_cold:6.1f} s  ({n_cold} cache files written)")
        wall_warm, doc2, _ = time_sweep(directions, cache, root, "warm")
        print(f"  warm (same cache folder):       {wall_warm:6.1f} s  ({_cache_entries(cache)} cache files)")
        same = doc["max_push_ns"] == doc2["max_push_ns"]
        print(f"  both runs give the same limits: {same}")
        # the batching before coarse passes and split batches, warm, alternating with the default
        old = ("--coarse-group", "0", "--pad-batches")
        time_sweep(directions, cache, root, "old0", old)  # compiles its (padded) shapes once
        w_new, w_old = [], []
        for r in range(2):
            w_old.append(time_sweep(directions, cache, root, f"old{r + 1}", old)[0])
            t_new, doc3, _ = time_sweep(directions, cache, root, f"new{r + 1}")
            w_new.append(t_new)
        print(f"  warm, alternating: default {min(w_new):.1f} s vs one coarse pass + padded batches "
              f"{min(w_old):.1f} s: ratio {min(w_new) / min(w_old):.2f}; same limits: {doc3['max_push_ns'] == doc['max_push_ns']}")
        tag = "" if directions == 36 else f"  (only {directions} directions: not the goal's sweep)"
        print(f"  goal {GOAL_SWEEP_S:.0f} s on 2 cores: cold {wall_cold / GOAL_SWEEP_S:.1f}x, "
              f"warm {wall_warm / GOAL_SWEEP_S:.1f}x the goal{tag}")
        for line in log.splitlines():
            if line.strip().startswith("wall time"):
                print(f"  (fig5's own report of the cold run: {line.strip()})")
        dirs = doc["directions_deg"]
        strat = list(doc["max_push_ns"])
        print("  " + f"{'dir':>5} " + " ".join(f"{s:>11}" for s in strat))
        for k, dd in enumerate(dirs):
            if dd % 90 == 0:
                print("  " + f"{dd:5.0f} " + " ".join(f"{doc['max_push_ns'][s][k]:11.1f}" for s in strat))

    print(f"\n2. LIP rollout throughput (LipSweepBackend._run = jit(vmap(lip_rollout)) from the prefix state, "
          f"{'float64' if jax.config.jax_enable_x64 else 'float32'})")
    rows = tick_rates(batches, horizon, min_time)
    print(f"  {'batch':>6} {'compile [s]':>11} {'run [s]':>9} {'reps':>4} {'ticks/s':>10} {'us/tick':>8} "
          f"{'trivial ticks/s':>15} {'LIP/trivial':>11} {'fallen':>7}")
    for r in rows:
        print(f"  {r['batch']:6d} {r['compile']:11.2f} {r['run']:9.4f} {r['reps']:4d} {r['rate']:10.3g} "
              f"{1e6 / r['rate']:8.2f} {r['trivial_rate']:15.3g} {r['ratio']:11.2e} {r['fallen']:7.2f}")
    print("  ticks/s = batch x horizon / median run time; trivial = jit(vmap(lax.scan of c*0.999+0.001 on 3 floats)),"
          " same batch and horizon, timed interleaved;\n  fallen = share of the batch (random pushes 0-40 N s, both strategies) fallen within the horizon.")
    if not a.no_sweep:
        big = rows[-1]
        print(f"  for scale: the sweep evaluated ~{n_cells} cells of 3000 ticks each; at {big['rate']:.3g} ticks/s "
              f"that is ~{n_cells * 3000 / big['rate']:.1f} s of pure simulation (batches padded to powers of two add more)")
    return rows


if __name__ == "__main__":
    main()
