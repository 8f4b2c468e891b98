"""Section 1 of the core benchmark (:mod:`experiments.bench_core`): the push-recovery solve,
one call against the dispatch floor (in this process and in a child with synchronous
dispatch), baseline against new, batched (one ``jit(vmap)``, chunk sizes), and what bounds
the batched rate (XLA's cost model against what XLA sustains on this CPU)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

import dcmjax
from dcmjax.push import make_step_adjustment
from experiments.bench_core_baseline import baseline_checked, baseline_step_adjustment
from experiments.bench_core_problems import DTYPE, solve_batch, solve_problem
from experiments.bench_core_timing import count_reductions, count_thunks, first_call, latency, med_p90_us, run_sync_child, wall


def calibrate(quick: bool) -> dict:
    """What XLA:CPU sustains here on easy code, with the threads it uses: a fused chain of
    200 dependent multiply-adds per element over 2^20 floats (flop/s), and a loop of
    x <- 0.999 x + 0.001 over an array of 64 MB (through memory) and of 256 KB (through
    cache), in bytes read + written per second."""
    min_time = 0.3 if quick else 1.0
    n = 1 << 20
    a = jax.block_until_ready(jax.random.uniform(jax.random.PRNGKey(5), (n,), DTYPE, 0.5, 1.0))
    b = jax.block_until_ready(a * 0.5)
    n_fma = 200

    def chain(a, b):
        x = a
        for i in range(n_fma):
            x = x * b + a if i % 2 else x * a - b
        return x

    fc = jax.jit(chain)
    jax.block_until_ready(fc(a, b))
    dt_fma, _ = wall(fc, (a, b), min_time, 5)

    def stream(x, reps):
        return jax.lax.fori_loop(0, reps, lambda i, y: y * 0.999 + 0.001, x)

    out = {"flops": 2 * n_fma * n / dt_fma}
    for name, size, reps in (("dram", 16 << 20, 8), ("cache", 64 << 10, 2000)):
        x = jax.block_until_ready(jnp.ones((size,), DTYPE))
        fs = jax.jit(stream, static_argnums=1)
        jax.block_until_ready(fs(x, reps))
        dt, _ = wall(fs, (x, reps), min_time, 5)
        out[name] = 2 * x.nbytes * reps / dt
    return out


def measure_solve_latency(quick: bool) -> dict:
    """Section 1, one call (everything that depends on the dispatch mode)."""
    gait, foot, plan, t, xi = solve_problem()
    res = {"compile_s": {}}
    old_jit = jax.jit(baseline_step_adjustment)
    new_jit = dcmjax.step_adjustment.jitted
    fast_full = make_step_adjustment(gait, foot)
    fast = make_step_adjustment(gait, foot, ("index", "dp"))
    full_args, fast_args = (plan, gait, foot, t, xi), (plan, t, xi)
    x_small = jnp.zeros(3, DTYPE)
    cases = {
        "floor": (jax.jit(lambda x: x + 1), (x_small,)),
        "floor_full": (jax.jit(lambda plan, gait, foot, t, xi: t + 1), full_args),
        "floor_fast": (jax.jit(lambda plan, t, xi: t + 1), fast_args),
        "floor_fast_out": (jax.jit(lambda plan, t, xi: ((t > 0).astype(jnp.int32), xi[:2] + 1)), fast_args),
        # the same with one reduction op over 8 lanes: what XLA:CPU charges for a reduction
        "floor_reduce": (jax.jit(lambda plan, t, xi: ((t > 0).astype(jnp.int32),
                                                       xi[:2] + jnp.min(plan.footsteps[:8, 0] * t))), fast_args),
        "old_jit": (old_jit, full_args),
        "old_checked": (baseline_checked(old_jit), full_args),
        "new_jit": (new_jit, full_args),
        "new_checked": (dcmjax.step_adjustment, full_args),
        "fast_full": (fast_full, fast_args),
        "fast": (fast, fast_args),
    }
    for k, (fn, a) in cases.items():
        if k != "old_checked" and k != "new_checked":
            res["compile_s"][k] = first_call(fn, *a)
    ref, out = old_jit(*full_args), new_jit(*full_args)
    res["check"] = {"index": int(out.index), "dp": [float(v) for v in out.dp],
                    "max |new - old|": max(float(jnp.max(jnp.abs(jnp.asarray(u, float) - jnp.asarray(v, float))))
                                           for u, v in zip(out, ref))}
    n_calls, rounds = (600, 3) if quick else (6000, 6)
    lat = latency(cases, n_calls, rounds)
    res["latency_us"] = {k: med_p90_us(v) for k, v in lat.items()}
    res["n_calls"] = len(lat["floor"])
    res["thunks"] = {k: count_thunks(cases[k][0], *cases[k][1])
                     for k in ("floor_reduce", "old_jit", "new_jit", "fast_full", "fast")}
    res["reductions"] = {k: count_reductions(cases[k][0], *cases[k][1]) for k in ("new_jit", "fast")}
    res["flops"] = {}
    for k in ("floor_fast", "old_jit", "new_jit", "fast"):
        ca = cases[k][0].lower(*cases[k][1]).compile().cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        res["flops"][k] = float(ca.get("flops", 0.0))
    return res


def measure_solve_sync_child(quick: bool, x64: bool):
    """The one-call part of section 1 in a child process with synchronous CPU dispatch."""
    return run_sync_child("--solve-latency-only", quick, x64)


def measure_solve(quick: bool, chunk: int, sync_child: bool, x64: bool) -> dict:
    """Section 1: one call (this process, and a child with synchronous dispatch if
    ``sync_child``; ``x64``: the child's --x64, as this process's), batched (batches larger
    than ``chunk`` as ``lax.map`` over chunks of that size)."""
    res = measure_solve_latency(quick)
    res["sync"] = measure_solve_sync_child(quick, x64) if sync_child else None
    gait, foot, plan, _, _ = solve_problem()

    # batched: jit(vmap) over (t, xi) with plan, gait and foot shared (constants); old and
    # new interleaved, the best of rounds
    key = jax.random.PRNGKey(0)
    impls = {"old": baseline_step_adjustment, "new": dcmjax.step_adjustment.raw}
    one = {k: (lambda t, xi, f=f: f(plan, gait, foot, t, xi)) for k, f in impls.items()}
    batches = [1_000, 10_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    min_time, min_reps = (0.2, 3) if quick else (1.0, 3)
    rounds = 2 if quick else 3
    res["batched"] = []
    for bsz in batches:
        tb, xib = solve_batch(jax.random.fold_in(key, bsz), plan, gait, bsz)
        row = {"batch": bsz, "chunks": -(-bsz // chunk)}
        fns = {k: batched(f, chunk, bsz) for k, f in one.items()}
        for k, fn in fns.items():
            row[f"compile_{k}"] = first_call(fn, tb, xib)
        best = {k: np.inf for k in fns}
        for _ in range(rounds):
            for k, fn in fns.items():
                best[k] = min(best[k], wall(fn, (tb, xib), min_time, min_reps)[0])
        for k in fns:
            row[f"per_s_{k}"] = bsz / best[k]
        o, nw = fns["old"](tb, xib), fns["new"](tb, xib)
        row["moved"] = float(jnp.mean(jnp.any(nw.dp != 0, axis=-1)))
        row["max_diff"] = float(jnp.max(jnp.abs(o.dp - nw.dp)))
        res["batched"].append(row)

    # the largest batch as consecutive calls on chunks of it (split before timing; one
    # jit(vmap) per chunk size, dispatched asynchronously): chunks that keep the arrays
    # between kernels in cache, against the dispatch cost of each call
    bsz = batches[-1]
    tb, xib = solve_batch(jax.random.fold_in(key, bsz), plan, gait, bsz)
    res["chunk_sweep"] = []
    for c in ([1_000, 2_000, 5_000] if quick else [2_000, 5_000, 10_000, 20_000, 50_000, 200_000]):
        parts = jax.block_until_ready([(tb[i:i + c], xib[i:i + c]) for i in range(0, bsz, c)])
        calls = {}
        for k, f in one.items():
            fv = jax.jit(jax.vmap(f))
            calls[k] = lambda fv=fv, parts=parts: [fv(a, b) for a, b in parts]
            jax.block_until_ready(calls[k]())
        rate = {k: 0.0 for k in calls}
        for _ in range(rounds):
            for k, call in calls.items():
                rate[k] = max(rate[k], bsz / wall(call, (), min_time, min_reps)[0])
        res["chunk_sweep"].append((c, rate["old"], rate["new"]))

    # the same solves over every local device (dcmjax.shard; on a CPU the experiments split
    # the host into one device per core, see experiments/__init__): a slice per device
    res["sharded"], res["sharded_fast"] = [], []
    n_dev = jax.local_device_count()
    fast = make_step_adjustment(gait, foot, ("index", "dp"))
    if n_dev > 1:
        from dcmjax import shard

        paths = {"general": jax.vmap(one["new"]), "fast": jax.vmap(lambda t, xi: fast(plan, t, xi))}
        for name, f in paths.items():
            fn = shard.shard_batch(f, in_axes=(0, 0))
            for bsz in [shard.round_up(b, n_dev) for b in ([10_000] if quick else [10_000, 100_000])]:
                tb, xib = solve_batch(jax.random.fold_in(key, bsz), plan, gait, bsz)
                args = [jax.device_put(x, fn.batched) for x in (tb, xib)]
                first_call(fn.jitted, *args)
                best = min(wall(fn.jitted, args, min_time, min_reps)[0] for _ in range(rounds))
                res["sharded" if name == "general" else "sharded_fast"].append((bsz, n_dev, bsz / best))

    # what the batched program does per solve: XLA's cost model and its kernel count
    cb = 4096
    tb, xib = solve_batch(jax.random.fold_in(key, 3), plan, gait, cb)
    costs = {}
    for k, f in {**one, "fast": lambda t, xi: fast(plan, t, xi)}.items():
        fv = jax.jit(jax.vmap(f))
        ca = fv.lower(tb, xib).compile().cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        costs[k] = {q: float(ca.get(q, 0.0)) / cb for q in ("flops", "transcendentals", "bytes accessed")}
        costs[k]["kernels"] = count_thunks(fv, tb, xib)[0]
    res["cost_per_solve"] = costs
    res["calibration"] = calibrate(quick)
    return res


def batched(fn1, chunk: int, batch: int):
    """jit(vmap(fn1)) over the leading axis of the args; when the batch is larger than
    ``chunk``, lax.map over chunks (vmap of ``chunk`` elements each) to bound memory."""
    if batch <= chunk:
        return jax.jit(jax.vmap(fn1))
    return jax.jit(lambda *a: jax.lax.map(lambda x: fn1(*x), a, batch_size=chunk))
