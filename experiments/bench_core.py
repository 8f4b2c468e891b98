"""Benchmark of the core dcmjax laws on the CPU: the push-recovery solve and the generator
tick, one call against JAX's dispatch floor and batched, next to the paper's figures.

Run from the repository root::

    python -m experiments.bench_core               # full run
    python -m experiments.bench_core --solve-only  # section 1 alone
    python -m experiments.bench_core --quick       # smoke test (small batches, few repeats)
    python -m experiments.bench_core --x64         # float64 instead of float32

Everything printed is measured in this run (``time.perf_counter``). Every jitted function
is called once (trace + compile, reported separately) and warmed up before it is timed;
latencies are per call, ``block_until_ready`` included, with arrays already on device.
Cases compared with each other are timed interleaved (a noisy neighbour on the cores hits
them alike); the numbers are ratios of this run, not asserted anywhere.

Sections
--------
1. the push-recovery solve (``step_adjustment``), at an instant in single support with a
   DCM error that moves the footstep. One call: the dispatch floor (``jit(x + 1)``, and a
   jitted function of the same input arrays that returns ``t + 1``), the baseline (the
   implementation before issue 13, kept in this file: ``baseline_step_adjustment``), the
   new ``step_adjustment`` (checked and ``.jitted``) and the fast path
   ``make_step_adjustment(gait, foot, ("index", "dp"))``; each latency over the floor of
   its own inputs. Batched: ``jit(vmap)`` over (t, xi) with one plan, baseline and new, at
   batch 1e3 .. 1e6 (``lax.map`` over chunks of ``--chunk`` above that), and the new path
   by chunk size. What bounds the batched rate: XLA's cost model of the vmapped program
   (flops, bytes moved between its kernels, per solve) against what XLA sustains on this
   CPU on easy code (a fused multiply-add chain; a streaming pass over 64 MB).
2. single-tick latency of ``dcmjax.generator_tick.jitted`` (and the checked public
   ``generator_tick``), with a DCM error large enough that the stepping strategy moves a
   footstep, next to a trivial ``jax.jit(lambda x: x + 1)`` (the dispatch floor) and a
   trivial function with the tick's inputs / outputs. The tick is measured a second time
   in a child process with ``jax_cpu_enable_async_dispatch=False`` (a setting that must
   be made before the CPU backend starts).
3. batched throughput of the generator tick vmapped over robots (each with its own
   state) at 1e3, 1e5.
4. the paper's figures (45 us per tick, 10 us per push-recovery solve, Matlab/Simulink
   at 1 kHz on the robot) and the ratios.
5. where the tick's time goes: the stages of the tick jitted one by one, the size of
   the compiled program, and the stages of the batched solve (skip with --no-profile).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

PAPER_TICK_US = 45.0  # per generator tick on the robot (Matlab/Simulink, 1 kHz)
PAPER_SOLVE_US = 10.0  # per push-recovery solve on the robot
GOAL_TICK_FLOOR_RATIO = 2.0  # tick within 2x of JAX's dispatch floor
GOAL_SOLVES_PER_S = 1e7  # batched push-recovery solves per second on 2 cores


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smaller batches and repeats (smoke test)")
    p.add_argument("--x64", action="store_true", help="enable float64 (default: float32)")
    p.add_argument("--no-profile", action="store_true", help="skip the profile of the tick's stages")
    p.add_argument("--no-sync-child", action="store_true",
                   help="skip the child process that times the tick with synchronous CPU dispatch")
    p.add_argument("--solve-only", action="store_true", help="only section 1 (the push-recovery solve)")
    p.add_argument("--chunk", type=int, default=1 << 20,
                   help="batches larger than this are run as lax.map over chunks of this size")
    # internal: the child process that measures the tick with synchronous dispatch
    p.add_argument("--tick-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--solve-latency-only", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--sync-dispatch", action="store_true", help=argparse.SUPPRESS)
    return p.parse_args(argv)


ARGS = parse_args() if __name__ == "__main__" else parse_args([])

import jax  # noqa: E402

jax.config.update("jax_enable_x64", bool(ARGS.x64))
if ARGS.sync_dispatch:
    jax.config.update("jax_cpu_enable_async_dispatch", False)

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import dcmjax  # noqa: E402
from dcmjax import polygon  # noqa: E402
from dcmjax.dcm import dcm_from_phase, phase_at  # noqa: E402
from dcmjax.push import (  # noqa: E402
    adjustment_from_error,
    ankle_polygon,
    ankle_terms,
    limit_footstep,
    make_step_adjustment,
)

DTYPE = jnp.float64 if ARGS.x64 else jnp.float32


# --- timing helpers ----------------------------------------------------------------------


def first_call(fn, *args):
    """Time of the first call (trace + compile + one run) [s]."""
    t0 = time.perf_counter()
    jax.block_until_ready(fn(*args))
    return time.perf_counter() - t0


def latency(cases: dict, n_calls: int, rounds: int, warm: int = 200) -> dict:
    """Per-call latency [s] of several (fn, args) cases, interleaved in ``rounds`` rounds
    so that a noisy neighbour hits all cases alike. Returns name -> samples array."""
    samples = {k: [] for k in cases}
    per_round = max(1, n_calls // rounds)
    for fn, args in cases.values():
        for _ in range(warm):
            jax.block_until_ready(fn(*args))
    for _ in range(rounds):
        for name, (fn, args) in cases.items():
            for _ in range(20):
                jax.block_until_ready(fn(*args))
            buf = np.empty(per_round)
            for k in range(per_round):
                t0 = time.perf_counter()
                jax.block_until_ready(fn(*args))
                buf[k] = time.perf_counter() - t0
            samples[name].append(buf)
    return {k: np.concatenate(v) for k, v in samples.items()}


def med_p90_us(s):
    return float(np.median(s) * 1e6), float(np.percentile(s, 90) * 1e6)


def wall(fn, args, min_time: float, min_reps: int, max_reps: int = 10_000):
    """Median wall time [s] of fn(*args) (already compiled and warm), repeated until
    ``min_time`` seconds or ``max_reps`` calls have been spent (at least ``min_reps``)."""
    ts = []
    t_start = time.perf_counter()
    while len(ts) < min_reps or (time.perf_counter() - t_start < min_time and len(ts) < max_reps):
        t0 = time.perf_counter()
        jax.block_until_ready(fn(*args))
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), len(ts)


_BYTES = {"pred": 1, "s8": 1, "u8": 1, "s16": 2, "u16": 2, "f16": 2, "bf16": 2, "s32": 4, "u32": 4,
          "f32": 4, "s64": 8, "u64": 8, "f64": 8}


def count_thunks(jitted, *args):
    """(top-level ops of the compiled program, YNNPACK fusions among them, largest
    top-level buffer [bytes]).

    XLA:CPU runs one thunk per top-level op. Its ThunkExecutor runs them inline on the
    calling thread only if every buffer is <= 512 bytes (or the program is a chain, or
    has <= 8 thunks); otherwise it schedules them on its thread pool."""
    import re

    text = jitted.lower(*args).compile().as_text()
    entry = text[text.index("ENTRY"):]
    entry = entry[: entry.index("\n}")]
    ops = re.findall(r"= \S+ ([\w-]+)\(", entry)
    ops = [o for o in ops if o not in ("parameter", "constant", "get-tuple-element", "bitcast")]
    biggest = 0
    for line in entry.splitlines()[1:]:
        m = re.match(r"\s*(?:ROOT )?\S+ = (.*?) [\w-]+\(", line)
        if not m:
            continue
        for dt, dims in re.findall(r"(\w+)\[([\d,]*)\]", m.group(1)):
            if dt in _BYTES:
                biggest = max(biggest, _BYTES[dt] * int(np.prod([int(x) for x in dims.split(",") if x] or [1])))
    return len(ops), entry.count("__ynn_fusion"), biggest


# --- problem set-up ----------------------------------------------------------------------


def on_device(tree):
    """Every leaf (Python floats included) as a device array of the benchmark dtype."""

    def conv(x):
        x = jnp.asarray(x)
        return x.astype(DTYPE) if jnp.issubdtype(x.dtype, jnp.floating) else x

    return jax.block_until_ready(jax.tree.map(conv, tree))


def tick_problem():
    """Params, state and inputs of one tick in single support with a large DCM error."""
    params_py = dcmjax.GeneratorParams(foot=dcmjax.FootShape.rectangle(0.10, 0.06))
    params = on_device(params_py)
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    state = on_device(dcmjax.init_state(footsteps))
    gait = params.gait
    t = float(gait.t_start + 1.0 * gait.t_step + 0.25)  # mid single support of step 2
    ref = dcmjax.dcm_at(dcmjax.plan_dcm(footsteps, gait), gait, jnp.asarray(t, DTYPE))
    xi = ref.xi + jnp.asarray([0.08, 0.05, 0.0], DTYPE)  # well outside the ankle set
    inputs = on_device(dcmjax.GeneratorInputs(jnp.asarray(t, DTYPE), xi, jnp.zeros(2, DTYPE)))
    return params_py, params, state, inputs


def walking_times(key, gait, n_footsteps, batch):
    """Uniform times over the walking phases (single and double supports of steps 1..n-1)."""
    t0 = float(gait.t_start)
    t1 = float(dcmjax.walk_duration(gait, n_footsteps))
    return jax.random.uniform(key, (batch,), DTYPE, minval=t0, maxval=t1 - 1e-4)


def solve_batch(key, plan, gait, batch, sigma=0.05):
    """Random times and measured DCMs: the plan's DCM plus N(0, sigma^2) in x and y."""
    k1, k2 = jax.random.split(key)
    t = walking_times(k1, gait, plan.footsteps.shape[0], batch)
    xi_ref = jax.jit(jax.vmap(dcmjax.dcm_at.raw, in_axes=(None, None, 0)))(plan, gait, t).xi
    noise = sigma * jax.random.normal(k2, (batch, 3), DTYPE)
    xi = xi_ref + noise.at[:, 2].set(0.0)
    return jax.block_until_ready((t, xi))


def robot_batch(key, params, footsteps, batch, sigma=0.05):
    """Robots with their own (perturbed) footsteps, phase code, swing error, time, DCM."""
    k1, k2, k3, k4, k5 = jax.random.split(key, 5)
    n1 = footsteps.shape[0]
    feet = footsteps[None] + jax.random.uniform(k1, (batch, n1, 3), DTYPE, -1.0, 1.0) * jnp.asarray(
        [0.02, 0.01, 0.05], DTYPE
    )
    t = walking_times(k2, params.gait, n1, batch)
    plans = jax.vmap(dcmjax.plan_dcm.raw, in_axes=(0, None))(feet, params.gait)
    xi_ref = jax.vmap(dcmjax.dcm_at.raw, in_axes=(0, None, 0))(plans, params.gait, t).xi
    xi = xi_ref + (sigma * jax.random.normal(k3, (batch, 3), DTYPE)).at[:, 2].set(0.0)
    code = jax.random.randint(k4, (batch,), 0, 2 * n1, jnp.int32)
    swing = 0.01 * jax.random.normal(k5, (batch, 2), DTYPE)
    state = dcmjax.GeneratorState(feet, code, swing)
    inputs = dcmjax.GeneratorInputs(t, xi, 0.5 * swing)
    return jax.block_until_ready((state, inputs))


# --- the push-recovery solve: baseline (the implementation before issue 13) -------------
#
# The ankle-set polygon and the projection as they were at commit da782d1 (before the
# issue-13 rewrite), composed with the unchanged phase, DCM and ankle-set coefficients:
# a 2 x 2 matmul per rotation, the merge by a one-hot permutation matmul and a cumsum,
# reductions over the size-2 coordinate axis, jnp.ldexp for the edge scale; and the
# checks of that time (the gait and foot checked on every call, through NumPy).


def _old_rotate(vertices, yaw):
    return vertices @ polygon.rotation(yaw).T


def _old_minkowski_sum(a, b):
    ea, eb = polygon.edges(a), polygon.edges(b)

    def angles(e):
        zero = jnp.sum(e * e, axis=-1) == 0
        return jax.lax.stop_gradient(jnp.where(zero, 8.0, polygon.pseudo_angle(e[:, 0], e[:, 1])))

    ang_a, ang_b = angles(ea), angles(eb)
    start = a[jnp.argmin(ang_a)] + b[jnp.argmin(ang_b)]
    e_all, key = jnp.concatenate([ea, eb]), jnp.concatenate([ang_a, ang_b])
    k = key.shape[0]
    pos = jnp.arange(k)
    before = (key[None, :] < key[:, None]) | ((key[None, :] == key[:, None]) & (pos[None, :] < pos[:, None]))
    rank = jnp.sum(before, axis=1)
    steps = (rank[None, :] == pos[:, None]).astype(e_all.dtype) @ e_all
    verts = start + jnp.concatenate([jnp.zeros((1, 2), a.dtype), jnp.cumsum(steps[:-1], axis=0)])
    closed = pos >= jnp.sum(key < 8.0)
    return jnp.where(closed[:, None], start, verts)


def _old_project(vertices, point):
    a = vertices
    e = polygon.edges(a)
    ee = jnp.sum(e * e, axis=-1)
    d = point - a
    de = jnp.sum(d * e, axis=-1)
    finfo = jnp.finfo(ee.dtype)
    ee_max = jax.lax.stop_gradient(jnp.max(ee))
    scale = jnp.where(ee_max >= finfo.tiny, jnp.ldexp(jnp.ones_like(ee_max), jnp.frexp(ee_max)[1]), 1.0)
    ee_n, de_n = ee / scale, de / scale
    nondeg = jax.lax.stop_gradient(ee_n > (64.0 * finfo.eps) ** 2)
    mid = jax.lax.stop_gradient(nondeg & (de_n > 0) & (de_n < ee_n))
    t = jnp.where(mid, de_n / jnp.where(mid, ee_n, 1.0), jnp.where(nondeg & (de_n >= ee_n), 1.0, 0.0))
    q = a + t[:, None] * e
    inside = (jnp.all(jnp.where(nondeg, e[:, 0] * d[:, 1] - e[:, 1] * d[:, 0] >= 0, True)) & jnp.any(nondeg)
              & (polygon.area(a) > 0))
    q_boundary = q[jnp.argmin(jnp.sum((point - q) ** 2, axis=-1))]
    return jnp.where(inside, point, q_boundary), inside


def baseline_step_adjustment(plan, gait, foot, t, xi):
    """``step_adjustment.raw`` with the polygon code of da782d1 (see above)."""
    n = plan.footsteps.shape[0] - 1
    ph = phase_at(gait, n, t)
    ref = dcm_from_phase(plan, gait, ph)
    terms = ankle_terms(plan.footsteps, gait, ph)
    err = jnp.asarray(xi)[:2] - ref.xi[:2]
    poly = _old_minkowski_sum(terms.c_cur * _old_rotate(foot.vertices, terms.yaw_cur),
                              terms.c_next * _old_rotate(foot.vertices, terms.yaw_next))
    err_ankle, _ = _old_project(poly, err)
    err_step = err - err_ankle
    dp = jnp.where(terms.index >= 0, err_step / terms.f_step, 0.0)
    return dcmjax.StepAdjustment(terms.index, dp, terms.f_step, err, err_ankle, err_step)


def _old_finite(name, x):
    if not np.all(np.isfinite(np.asarray(x))):
        raise ValueError(f"{name}: must be finite")


def baseline_checked(jitted):
    """The checked call of da782d1: gait and foot validated on every call."""

    def call(plan, gait, foot, t, xi):
        gait.validate()
        foot.validate()
        if np.shape(t) != ():
            raise ValueError("t: expected a scalar")
        _old_finite("t", t)
        if np.shape(xi) not in ((2,), (3,)):
            raise ValueError("xi: expected shape (2,) or (3,)")
        _old_finite("xi", xi)
        return jitted(plan, gait, foot, t, xi)

    return call


# --- the push-recovery solve: latency, batched rate, and what bounds it --------------------


def solve_problem():
    """Plan of a 10-step walk, the paper's virtual foot, and one instant in single support
    with a DCM error well outside the ankle set (the footstep moves)."""
    gait = on_device(dcmjax.Gait())
    foot = on_device(dcmjax.FootShape.rectangle(0.10, 0.06))
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    plan = on_device(dcmjax.plan_dcm(footsteps, gait))
    t = jnp.asarray(float(gait.t_start + 1.0 * gait.t_step + 0.25), DTYPE)
    xi = on_device(dcmjax.dcm_at(plan, gait, t).xi + jnp.asarray([0.08, 0.05, 0.0], DTYPE))
    return gait, foot, plan, t, xi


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
    res["thunks"] = {k: count_thunks(cases[k][0], *cases[k][1]) for k in ("old_jit", "new_jit", "fast_full", "fast")}
    res["flops"] = {}
    for k in ("floor_fast", "old_jit", "new_jit", "fast"):
        ca = cases[k][0].lower(*cases[k][1]).compile().cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        res["flops"][k] = float(ca.get("flops", 0.0))
    return res


def measure_solve_sync_child(quick: bool):
    """The one-call part of section 1 in a child process with synchronous CPU dispatch."""
    return run_sync_child("--solve-latency-only", quick)


def run_sync_child(section_flag: str, quick: bool):
    """Run one section of this benchmark in a child process with synchronous CPU dispatch;
    returns the JSON it prints last (None, reported, if the child fails)."""
    cmd = [sys.executable, "-m", "experiments.bench_core", section_flag, "--sync-dispatch"]
    cmd += ["--quick"] * quick + ["--x64"] * ARGS.x64
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=dict(os.environ),
                             cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    except subprocess.CalledProcessError as e:  # report, do not hide the main results
        print("  sync-dispatch child failed:\n" + e.stderr[-2000:])
        return None
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("JSON ")][-1]
    return json.loads(line[5:])


def measure_solve(quick: bool) -> dict:
    """Section 1: one call (this process, and a child with synchronous dispatch), batched."""
    res = measure_solve_latency(quick)
    res["sync"] = None if ARGS.no_sync_child else measure_solve_sync_child(quick)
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
        row = {"batch": bsz, "chunks": -(-bsz // ARGS.chunk)}
        fns = {k: batched(f, ARGS.chunk, bsz) for k, f in one.items()}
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

    # what the batched program does per solve: XLA's cost model and its kernel count
    cb = 4096
    tb, xib = solve_batch(jax.random.fold_in(key, 3), plan, gait, cb)
    costs = {}
    for k, f in one.items():
        fv = jax.jit(jax.vmap(f))
        ca = fv.lower(tb, xib).compile().cost_analysis()
        ca = ca[0] if isinstance(ca, (list, tuple)) else ca
        costs[k] = {q: float(ca.get(q, 0.0)) / cb for q in ("flops", "transcendentals", "bytes accessed")}
        costs[k]["kernels"] = count_thunks(fv, tb, xib)[0]
    res["cost_per_solve"] = costs
    res["calibration"] = calibrate(quick)
    return res


def print_solve(r: dict) -> None:
    chk = r["check"]
    print(f"  test solve: moves footstep {chk['index']} by ({chk['dp'][0]:+.4f}, {chk['dp'][1]:+.4f}) m; "
          f"new vs baseline: max |difference| {chk['max |new - old|']:.2g} over all outputs")
    print("  paths: baseline = the implementation before issue 13 (commit da782d1), in this process;")
    print("         new = this tree. 'fast' = make_step_adjustment(gait, foot, ('index', 'dp')): (plan, t, xi)")
    print("         -> (index, dp), gait and foot checked once and baked in.")
    th = r["thunks"]
    rows = [
        ("floor: jit(lambda x: x + 1), x (3,)", "floor", None),
        ("floor F: (plan, gait, foot, t, xi) -> t + 1 (12 arrays in)", "floor_full", None),
        ("floor S: (plan, t, xi) -> t + 1 (6 arrays in)", "floor_fast", None),
        ("floor S2: (plan, t, xi) -> 2 arrays (the fast path's signature)", "floor_fast_out", None),
        ("baseline jit(step_adjustment.raw) (12 in / 6 out)", "old_jit", "floor_full"),
        ("baseline step_adjustment, checked", "old_checked", "floor_full"),
        ("new step_adjustment.jitted (12 in / 6 out)", "new_jit", "floor_full"),
        ("new step_adjustment, checked", "new_checked", "floor_full"),
        ("new make_step_adjustment(gait, foot): (plan, t, xi) -> 6 out", "fast_full", "floor_fast"),
        ("new make_step_adjustment(..., ('index', 'dp'))", "fast", "floor_fast"),
    ]
    modes = [("async dispatch (default)", r)] + ([("sync dispatch (child)", r["sync"])] if r.get("sync") else [])
    print(f"    {'one call: median [us] (x its own floor)':60s} {'kernels':>7s}" + "".join(f"{m:>27s}" for m, _ in modes))
    for lab, k, own in rows:
        kk = f"{th[k][0]:>7d}" if k in th else f"{'':>7s}"
        cells = ""
        for _, rr in modes:
            m = rr["latency_us"][k][0]
            cells += f"{m:>17.1f}" + (f" ({m / rr['latency_us'][own][0]:>5.2f}x)" if own else f"{'':>10s}")
        print(f"    {lab:60s} {kk}{cells}")
    for m, rr in modes:
        lt = rr["latency_us"]
        ratio = lt["fast"][0] / lt["floor_fast"][0]
        per_kernel = (lt["fast"][0] - lt["floor_fast_out"][0]) / max(th["fast"][0] - 1, 1)
        room = max(GOAL_TICK_FLOOR_RATIO * lt["floor_fast"][0] - lt["floor_fast_out"][0], 0) / per_kernel + 1
        print(f"  {m}: fast path / its floor {ratio:.2f}x (goal <= {GOAL_TICK_FLOOR_RATIO:g}x: "
              f"{'MET' if ratio <= GOAL_TICK_FLOOR_RATIO else 'NOT met'}), / jit(x + 1) "
              f"{lt['fast'][0] / lt['floor'][0]:.2f}x; baseline jit {lt['old_jit'][0] / lt['floor_full'][0]:.2f}x its floor; "
              f"speed-up: checked {lt['old_checked'][0] / lt['new_checked'][0]:.1f}x, jitted "
              f"{lt['old_jit'][0] / lt['new_jit'][0]:.2f}x, fast path vs baseline jit {lt['old_jit'][0] / lt['fast'][0]:.2f}x")
        if rr is r and r.get("sync"):
            hand = lt["fast"][0] - r["sync"]["latency_us"]["fast"][0]
            print(f"    async - sync for the fast path: {hand:.1f} us (the hand-off to a worker thread and back; "
                  f"{rr['n_calls']} timed calls each, interleaved)")
        else:
            print(f"    (fast - floor S2) / (kernels - 1) = {per_kernel:.2f} us per kernel: the goal leaves room for "
                  f"about {room:.0f} kernels ({rr['n_calls']} timed calls each, interleaved)")
    fl = r["flops"]
    print("  what bounds one call: (1) with async dispatch, XLA's CPU client runs a program inline only when its")
    print(f"  cost model counts < 1000 flops (the floors: {fl['floor_fast']:.0f}); the solve counts {fl['fast']:.0f} "
          f"(baseline {fl['old_jit']:.0f}), so it runs on a")
    print("  worker thread: a hand-off each way, which on this 2-core VM costs tens to hundreds of microseconds")
    print("  depending on what the other core is doing (busy or asleep). Synchronous dispatch")
    print("  (jax.config.update('jax_cpu_enable_async_dispatch', False) before the first computation) runs it")
    print("  inline. (2) XLA:CPU runs each kernel of the compiled program as a thunk of its own (the per-kernel")
    print("  cost above): the fast path compiles to the number of kernels shown, where the goal leaves room for")
    print("  the number printed.")

    print(f"  batched: one jit(vmap) over (t, xi), plan/gait/foot shared (lax.map over chunks of {ARGS.chunk} "
          f"above that); best of interleaved rounds")
    print(f"    {'batch':>9s} {'baseline/s':>11s} {'new/s':>11s} {'new/old':>8s} {'ns/solve':>9s} "
          f"{'compile o/n [s]':>16s} {'moved':>6s} {'max|d dp|':>10s}")
    for row in r["batched"]:
        print(f"    {row['batch']:>9d} {fmt_rate(row['per_s_old']):>11s} {fmt_rate(row['per_s_new']):>11s} "
              f"{row['per_s_new'] / row['per_s_old']:>7.2f}x {1e9 / row['per_s_new']:>9.0f} "
              f"{row['compile_old']:>7.2f} /{row['compile_new']:>7.2f} {row['moved']:>6.2f} {row['max_diff']:>10.2g}")
    print(f"  batch {r['batched'][-1]['batch']} as consecutive jit(vmap) calls on chunks of it:")
    print(f"    {'chunk':>9s} {'baseline/s':>11s} {'new/s':>11s} {'new/old':>8s} {'ns/solve':>9s}")
    for c, vo, vn in r["chunk_sweep"]:
        print(f"    {c:>9d} {fmt_rate(vo):>11s} {fmt_rate(vn):>11s} {vn / vo:>7.2f}x {1e9 / vn:>9.0f}")
    best = max(max(row["per_s_new"] for row in r["batched"]), max(v for _, _, v in r["chunk_sweep"]))
    print(f"  best: {fmt_rate(best)} solves/s; goal 1e7 on {os.cpu_count()} cores: "
          f"{'MET' if best >= GOAL_SOLVES_PER_S else 'NOT met'} ({best / GOAL_SOLVES_PER_S:.2g}x of it)")

    cal, cost = r["calibration"], r["cost_per_solve"]
    print("  what bounds the batched rate (XLA's cost model of the vmapped program, per solve):")
    for k in ("old", "new"):
        c = cost[k]
        print(f"    {'baseline' if k == 'old' else 'new':8s}: {c['flops']:.0f} flop, {c['transcendentals']:.0f} "
              f"transcendentals, {c['bytes accessed']:.0f} B read and written by its {c['kernels']} kernels")
    c = cost["new"]
    comp = cal["flops"] / c["flops"]
    dram, cache = cal["dram"] / c["bytes accessed"], cal["cache"] / c["bytes accessed"]
    print(f"    this CPU under XLA: {cal['flops'] / 1e9:.1f} GFLOP/s on a fused multiply-add chain; reads at "
          f"{cal['dram'] / 1e9:.1f} GB/s from memory, {cal['cache'] / 1e9:.1f} GB/s from cache")
    print(f"    ceilings for the new program: compute {fmt_rate(comp)} solves/s; traffic between kernels "
          f"{fmt_rate(dram)} solves/s through memory, {fmt_rate(cache)} through cache")
    print(f"    measured best {fmt_rate(best)} solves/s: {best / comp:.0%} of the compute ceiling, "
          f"{best / cache:.0%} of the cache one ({best * c['flops'] / 1e9:.2f} GFLOP/s sustained)")
    print(f"    10^7 solves/s would need {1e7 * c['flops'] / 1e9:.0f} GFLOP/s and "
          f"{1e7 * c['bytes accessed'] / 1e9:.0f} GB/s between kernels")


# --- sections ----------------------------------------------------------------------------


def measure_tick(quick: bool) -> dict:
    """Section 1 (everything that depends on the dispatch mode)."""
    n_calls, rounds = (600, 3) if quick else (6000, 6)
    params_py, params, state, inputs = tick_problem()
    tick_jit = dcmjax.generator_tick.jitted
    tick_checked = dcmjax.generator_tick

    res = {"compile_s": {}}
    res["compile_s"]["generator_tick.jitted"] = first_call(tick_jit, params, state, inputs)
    res["compile_s"]["generator_tick (checked)"] = first_call(tick_checked, params, state, inputs)
    res["compile_s"]["generator_tick.jitted, Python-float params"] = first_call(tick_jit, params_py, state, inputs)

    _, out = tick_jit(params, state, inputs)
    res["stepping_active"] = bool(out.index >= 0) and bool(jnp.any(out.dp != 0))
    vec = lambda x: "(" + ", ".join(f"{float(v):+.4f}" for v in np.asarray(x)) + ")"  # noqa: E731
    res["tick_check"] = {
        "kind": int(out.kind), "step": int(out.step), "index": int(out.index),
        "xi_error": vec(out.xi_error), "dp": vec(out.dp), "dp_unlimited": vec(out.dp_unlimited),
    }

    x_small = jnp.zeros(3, DTYPE)
    floor = jax.jit(lambda x: x + 1)
    res["compile_s"]["floor jit(x + 1)"] = first_call(floor, x_small)
    leaves = jax.tree.leaves((params, state, inputs))
    n_out = len(jax.tree.leaves(jax.eval_shape(tick_jit, params, state, inputs)))
    sig_floor = jax.jit(lambda *xs: tuple(xs[k % len(xs)] + 1 for k in range(n_out)))
    res["compile_s"]["floor, tick signature"] = first_call(sig_floor, *leaves)
    res["n_in"], res["n_out"] = len(leaves), n_out

    # diagnostic: the same tick with one input and one output array (ravel_pytree)
    from jax.flatten_util import ravel_pytree

    flat_in, unravel = ravel_pytree((params, state, inputs))
    tick_packed = jax.jit(lambda v: ravel_pytree(dcmjax.generator_tick.raw(*unravel(v)))[0])
    res["compile_s"]["tick, packed in/out (diagnostic)"] = first_call(tick_packed, flat_in)

    cases = {
        "floor": (floor, (x_small,)),
        "tick_packed": (tick_packed, (flat_in,)),
        "tick": (tick_jit, (params, state, inputs)),
        "floor_sig": (sig_floor, tuple(leaves)),
        "tick_checked": (tick_checked, (params, state, inputs)),
        "tick_pyfloat": (tick_jit, (params_py, state, inputs)),
    }
    lat = latency(cases, n_calls, rounds)
    res["latency_us"] = {k: med_p90_us(v) for k, v in lat.items()}
    res["n_calls"] = len(lat["tick"])
    res["thunks"], res["ynn"], res["max_buffer"] = count_thunks(tick_jit, params, state, inputs)
    return res


def measure_tick_sync_child(quick: bool):
    """Section 1 again in a child process with jax_cpu_enable_async_dispatch=False."""
    return run_sync_child("--tick-only", quick)


def batched(fn1, chunk: int, batch: int):
    """jit(vmap(fn1)) over the leading axis of the args; when the batch is larger than
    ``chunk``, lax.map over chunks (vmap of ``chunk`` elements each) to bound memory."""
    if batch <= chunk:
        return jax.jit(jax.vmap(fn1))
    return jax.jit(lambda *a: jax.lax.map(lambda x: fn1(*x), a, batch_size=chunk))


def measure_throughput(quick: bool) -> dict:
    """Section 3: ticks/s (the solves are in section 1)."""
    res = {"tick": []}
    footsteps = jnp.asarray(dcmjax.straight_walk(10), DTYPE)
    key = jax.random.PRNGKey(0)
    min_time, min_reps = (0.2, 3) if quick else (1.5, 5)

    params = on_device(dcmjax.GeneratorParams(foot=dcmjax.FootShape.rectangle(0.10, 0.06)))
    tick_v = jax.vmap(dcmjax.generator_tick.raw, in_axes=(None, 0, 0))
    for b in [1_000, 10_000] if quick else [1_000, 100_000]:
        state, inputs = robot_batch(jax.random.fold_in(key, 7 * b), params, footsteps, b)
        fn = jax.jit(tick_v)
        tc = first_call(fn, params, state, inputs)
        for _ in range(3):
            jax.block_until_ready(fn(params, state, inputs))
        dt, reps = wall(fn, (params, state, inputs), min_time, min_reps)
        _, out = fn(params, state, inputs)
        moved = float(jnp.mean(jnp.any(out.dp != 0, axis=-1)))
        res["tick"].append(dict(batch=b, compile_s=tc, time_s=dt, reps=reps, per_s=b / dt, moved=moved))
    return res


def profile_stages(quick: bool) -> dict:
    """Section 4: the tick's stages jitted one by one (latency) and batched (throughput)."""
    _, params, state, inputs = tick_problem()
    gait, foot, feet = params.gait, params.foot, state.footsteps
    n = feet.shape[0] - 1
    plan = dcmjax.plan_dcm(feet, gait)
    ph = phase_at(gait, n, inputs.t)
    ref = dcm_from_phase(plan, gait, ph)
    terms = ankle_terms(plan.footsteps, gait, ph)
    err = inputs.xi[:2] - ref.xi[:2]
    poly = ankle_polygon(terms, foot)
    stance = feet[2]
    stages = {
        "phase_at": (lambda g, t: phase_at(g, n, t), (gait, inputs.t)),
        "plan_dcm (backward recursion)": (dcmjax.plan_dcm.raw, (feet, gait)),
        "dcm_from_phase": (dcm_from_phase, (plan, gait, ph)),
        "ankle_terms": (ankle_terms, (plan.footsteps, gait, ph)),
        "polygon.rotate": (polygon.rotate, (foot.vertices, terms.yaw_cur)),
        "ankle_polygon (rotate x2 + Minkowski sum)": (ankle_polygon, (terms, foot)),
        "polygon.project": (polygon.project, (poly, err)),
        "adjustment_from_error (polygon + project)": (adjustment_from_error, (terms, foot, err)),
        "limit_footstep": (limit_footstep, (feet[3, :2], stance, params.limits)),
        "step_adjustment (phase..adjustment)": (dcmjax.step_adjustment.raw, (plan, gait, foot, inputs.t, inputs.xi)),
        "generator_tick (all)": (dcmjax.generator_tick.raw, (params, state, inputs)),
    }
    jitted = {k: (jax.jit(f), a) for k, (f, a) in stages.items()}
    for f, a in jitted.values():
        jax.block_until_ready(f(*a))
    n_calls, rounds = (300, 2) if quick else (3000, 3)
    lat = latency(jitted, n_calls, rounds, warm=100)
    res = {"latency": {}, "thunks": {}, "batched": {}}
    for k, (f, a) in jitted.items():
        res["latency"][k] = med_p90_us(lat[k])
        res["thunks"][k] = count_thunks(f, *a)

    # batched stages of the push-recovery solve
    b = 10_000 if quick else 100_000
    t, xi = solve_batch(jax.random.PRNGKey(1), plan, gait, b)
    V = jax.vmap
    phs = jax.jit(V(lambda t: phase_at(gait, n, t)))(t)
    refs = jax.jit(V(lambda p: dcm_from_phase(plan, gait, p)))(phs)
    trs = jax.jit(V(lambda p: ankle_terms(plan.footsteps, gait, p)))(phs)
    errs = xi[:, :2] - refs.xi[:, :2]
    polys = jax.jit(V(lambda tr: ankle_polygon(tr, foot)))(trs)
    bstages = {
        "phase_at": (V(lambda t: phase_at(gait, n, t)), (t,)),
        "dcm_from_phase": (V(lambda p: dcm_from_phase(plan, gait, p)), (phs,)),
        "ankle_terms": (V(lambda p: ankle_terms(plan.footsteps, gait, p)), (phs,)),
        "ankle_polygon (rotate x2 + Minkowski sum)": (V(lambda tr: ankle_polygon(tr, foot)), (trs,)),
        "polygon.project": (V(polygon.project), (polys, errs)),
        "step_adjustment (all)": (V(lambda t, x: dcmjax.step_adjustment.raw(plan, gait, foot, t, x)), (t, xi)),
    }
    min_time, min_reps = (0.2, 3) if quick else (1.0, 5)
    for k, (f, a) in bstages.items():
        f = jax.jit(f)
        jax.block_until_ready(f(*a))
        dt, _ = wall(f, a, min_time, min_reps)
        res["batched"][k] = (b, dt, b / dt)
    return res


# --- report ------------------------------------------------------------------------------


def git_state():
    """HEAD and the modified library files (the tree may be edited while benchmarks run)."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(dcmjax.__file__)))
    try:
        head = subprocess.run(["git", "log", "-1", "--format=%h %s"], cwd=root, capture_output=True,
                              text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--", "dcmjax"], cwd=root, capture_output=True,
                               text=True, check=True).stdout.split("\n")
        dirty = [ln[3:] for ln in dirty if ln.strip()]
        return f"HEAD {head[:70]}; modified/untracked in dcmjax/: {', '.join(dirty) if dirty else 'none'}"
    except (OSError, subprocess.CalledProcessError):
        return "git state unknown"


def fmt_rate(x):
    return f"{x:.3g}"


def main():
    t_script = time.perf_counter()
    if ARGS.tick_only:
        print("JSON " + json.dumps(measure_tick(ARGS.quick)))
        return
    if ARGS.solve_latency_only:
        print("JSON " + json.dumps(measure_solve_latency(ARGS.quick)))
        return

    dev = jax.devices()[0]
    print("dcmjax core benchmark")
    print(f"  jax {jax.__version__}, backend {jax.default_backend()} ({dev.device_kind}), "
          f"{os.cpu_count()} CPU cores, dtype {jnp.dtype(DTYPE).name}, "
          f"x64 {'on' if ARGS.x64 else 'off'}, {'quick' if ARGS.quick else 'full'} run")
    print(f"  XLA_FLAGS={os.environ.get('XLA_FLAGS', '')!r}; dcmjax from {os.path.dirname(dcmjax.__file__)}")
    print(f"  tree: {git_state()}")
    try:
        print(f"  load average before the run: {', '.join(f'{v:.2f}' for v in os.getloadavg())} "
              f"(other processes share these cores: timings are of this run, ratios in the same run)")
    except OSError:
        pass

    # 1. the push-recovery solve ----------------------------------------------------------
    print("\n[1] push-recovery solve (step_adjustment): one call against the dispatch floor, batched rate; "
          "baseline vs new")
    solve = measure_solve(ARGS.quick)
    print_solve(solve)
    if ARGS.solve_only:
        print(f"\ntotal script time {time.perf_counter() - t_script:.1f} s")
        return

    # 2. tick latency ---------------------------------------------------------------------
    print("\n[2] single-tick latency (per call, block_until_ready, device-resident inputs)")
    tick = measure_tick(ARGS.quick)
    sync = None if ARGS.no_sync_child else measure_tick_sync_child(ARGS.quick)
    chk = tick["tick_check"]
    print(f"  test tick: kind {chk['kind']} (1 = single support), step {chk['step']}, "
          f"xi error {chk['xi_error']} m -> moves footstep {chk['index']} by {chk['dp']} m "
          f"(unlimited {chk['dp_unlimited']}); stepping active: {tick['stepping_active']}")
    print("  compile (first call: trace + compile + run):")
    for k, v in tick["compile_s"].items():
        print(f"    {k:48s} {v * 1e3:9.1f} ms")
    print(f"  compiled tick: {tick['thunks']} top-level ops (thunks), {tick['ynn']} YNNPACK fusions, "
          f"largest buffer {tick['max_buffer']} B (> 512 B: XLA:CPU runs the thunks on its thread pool, "
          f"not inline); {tick['n_in']} input / {tick['n_out']} output arrays")
    labels = {
        "floor": "floor: jit(lambda x: x + 1), x (3,)",
        "floor_sig": f"floor with the tick's signature ({tick['n_in']} in/{tick['n_out']} out)",
        "tick": "generator_tick.jitted",
        "tick_checked": "generator_tick (checked, public)",
        "tick_pyfloat": "generator_tick.jitted, Python-float params",
        "tick_packed": "tick, packed: 1 input/1 output (diagnostic)",
    }
    modes = [("async dispatch (default)", tick)] + ([("sync dispatch (child)", sync)] if sync else [])
    print(f"  {'':48s} " + "".join(f"{m:>30s}" for m, _ in modes))
    print(f"  {'latency [us]: median / p90':48s} " + "".join(f"{'':>30s}" for _ in modes))
    for k, lab in labels.items():
        cells = "".join(f"{r['latency_us'][k][0]:>19.1f} / {r['latency_us'][k][1]:>8.1f}" for _, r in modes)
        print(f"    {lab:46s} {cells}")
    ratios = {}
    for m, r in modes:
        lt = r["latency_us"]
        ratios[m] = lt["tick"][0] / lt["floor"][0]
        met = ratios[m] <= GOAL_TICK_FLOOR_RATIO
        print(f"  {m}: tick / floor = {ratios[m]:.1f}x (checked: {lt['tick_checked'][0] / lt['floor'][0]:.1f}x, "
              f"vs signature floor {lt['tick'][0] / lt['floor_sig'][0]:.1f}x); "
              f"goal tick <= {GOAL_TICK_FLOOR_RATIO:g}x floor: {'MET' if met else 'NOT met'}  "
              f"({r['n_calls']} timed calls each)")

    # 3. tick throughput ------------------------------------------------------------------
    print("\n[3] batched ticks (jit(vmap(...)), median wall time per batch)")
    thr = measure_throughput(ARGS.quick)
    print("  generator tick: vmap(generator_tick.raw) over robots (own footsteps, phase, swing error)")
    print(f"    {'batch':>9s} {'compile [s]':>12s} {'time [ms]':>12s} {'reps':>6s} {'ticks/s':>10s} "
          f"{'us/tick':>9s} {'moved':>6s}")
    for r in thr["tick"]:
        print(f"    {r['batch']:>9d} {r['compile_s']:>12.2f} {r['time_s'] * 1e3:>12.3f} {r['reps']:>6d} "
              f"{fmt_rate(r['per_s']):>10s} {1e6 / r['per_s']:>9.3f} {r['moved']:>6.2f}")
    print("  ('moved': fraction of the batch whose footstep moved)")

    # 4. paper ---------------------------------------------------------------------------
    print("\n[4] the paper's figures (robot, Matlab/Simulink, 1 kHz): "
          f"{PAPER_TICK_US:g} us per generator tick, {PAPER_SOLVE_US:g} us per push-recovery solve")
    lt = tick["latency_us"]
    ls = solve["latency_us"]
    best_tick = max(thr["tick"], key=lambda r: r["per_s"])
    best_solve = max(solve["batched"], key=lambda r: r["per_s_new"])
    paper_rows = [
        ("generator tick, jitted, one call", lt["tick"][0], PAPER_TICK_US),
        ("generator tick, checked, one call", lt["tick_checked"][0], PAPER_TICK_US),
    ]
    if sync:
        paper_rows.append(("generator tick, jitted, sync dispatch", sync["latency_us"]["tick"][0], PAPER_TICK_US))
    paper_rows += [
        (f"generator tick, batched ({best_tick['batch']}), per tick", 1e6 / best_tick["per_s"], PAPER_TICK_US),
        ("push-recovery solve, fast path, one call", ls["fast"][0], PAPER_SOLVE_US),
    ]
    if solve.get("sync"):
        paper_rows.append(("push-recovery solve, fast path, sync dispatch", solve["sync"]["latency_us"]["fast"][0],
                           PAPER_SOLVE_US))
    paper_rows += [
        ("push-recovery solve, step_adjustment.jitted, one call", ls["new_jit"][0], PAPER_SOLVE_US),
        (f"push-recovery solve, batched ({best_solve['batch']}), per solve", 1e6 / best_solve["per_s_new"],
         PAPER_SOLVE_US),
    ]
    print(f"    {'':56s} {'ours [us]':>10s} {'paper [us]':>10s} {'ours/paper':>11s} {'speed-up':>9s}")
    for lab, ours, paper in paper_rows:
        print(f"    {lab:56s} {ours:>10.3f} {paper:>10.0f} {ours / paper:>11.3g} {paper / ours:>8.3g}x")

    # 5. profile -------------------------------------------------------------------------
    if not ARGS.no_profile:
        print("\n[5] where the tick's time goes (each stage jitted alone, async dispatch)")
        prof = profile_stages(ARGS.quick)
        print(f"    {'stage':48s} {'median [us]':>11s} {'p90 [us]':>9s} {'thunks':>7s} {'ynn':>4s} {'max buf [B]':>12s}")
        for k, (m, p) in prof["latency"].items():
            th, ynn, mb = prof["thunks"][k]
            print(f"    {k:48s} {m:>11.1f} {p:>9.1f} {th:>7d} {ynn:>4d} {mb:>12d}")
        print("  batched stages of the push-recovery solve:")
        print(f"    {'stage':48s} {'batch':>8s} {'time [ms]':>10s} {'per s':>10s}")
        for k, (b, dt, rate) in prof["batched"].items():
            print(f"    {k:48s} {b:>8d} {dt * 1e3:>10.2f} {fmt_rate(rate):>10s}")

    # summary table ----------------------------------------------------------------------
    print("\nsummary")
    r_fast = ls["fast"][0] / ls["floor_fast"][0]
    best_rate = max(max(r["per_s_new"] for r in solve["batched"]), max(v for _, _, v in solve["chunk_sweep"]))
    rows = [
        ("dispatch floor jit(x + 1) [us]", f"{ls['floor'][0]:.1f}", ""),
        ("solve floor, (plan, t, xi) -> t + 1 [us]", f"{ls['floor_fast'][0]:.1f}", ""),
        ("solve, make_step_adjustment -> (index, dp) [us]", f"{ls['fast'][0]:.1f}",
         f"{r_fast:.2f}x its floor (goal <= {GOAL_TICK_FLOOR_RATIO:g}x: {'met' if r_fast <= GOAL_TICK_FLOOR_RATIO else 'not met'})"),
        ("solve, step_adjustment.jitted [us]", f"{ls['new_jit'][0]:.1f}",
         (f"{ls['new_jit'][0] / ls['floor_full'][0]:.2f}x its floor; baseline {ls['old_jit'][0]:.1f} us "
          f"({ls['old_jit'][0] / ls['floor_full'][0]:.2f}x)")),
        ("solve, step_adjustment checked [us]", f"{ls['new_checked'][0]:.1f}", f"baseline {ls['old_checked'][0]:.1f} us"),
    ]
    if solve.get("sync"):
        lss = solve["sync"]["latency_us"]
        r_sync = lss["fast"][0] / lss["floor_fast"][0]
        rows += [
            ("solve, fast path, sync dispatch [us]", f"{lss['fast'][0]:.1f}",
             (f"{r_sync:.2f}x its floor {lss['floor_fast'][0]:.1f} us (goal <= {GOAL_TICK_FLOOR_RATIO:g}x: "
              f"{'met' if r_sync <= GOAL_TICK_FLOOR_RATIO else 'not met'})")),
            ("solve, step_adjustment.jitted, sync dispatch [us]", f"{lss['new_jit'][0]:.1f}",
             (f"{lss['new_jit'][0] / lss['floor_full'][0]:.2f}x its floor; baseline {lss['old_jit'][0]:.1f} us "
              f"({lss['old_jit'][0] / lss['floor_full'][0]:.2f}x)")),
        ]
    for r in solve["batched"]:
        rows.append((f"solves/s, batch {r['batch']:.0e}", fmt_rate(r["per_s_new"]),
                     f"baseline {fmt_rate(r['per_s_old'])} ({r['per_s_new'] / r['per_s_old']:.2f}x)"))
    rows.append(("best solves/s", fmt_rate(best_rate),
                 f"goal > {GOAL_SOLVES_PER_S:.0e}: {'met' if best_rate >= GOAL_SOLVES_PER_S else 'not met'}"))
    rows += [
        ("generator_tick.jitted [us]", f"{lt['tick'][0]:.1f}",
         f"{ratios[modes[0][0]]:.1f}x floor; paper {PAPER_TICK_US:g} us"),
        ("generator_tick checked [us]", f"{lt['tick_checked'][0]:.1f}", f"{lt['tick_checked'][0] / lt['floor'][0]:.1f}x floor"),
    ]
    if sync:
        lsy = sync["latency_us"]
        rows.append(("generator_tick.jitted, sync dispatch [us]", f"{lsy['tick'][0]:.1f}",
                     f"{lsy['tick'][0] / lsy['floor'][0]:.1f}x its floor {lsy['floor'][0]:.1f} us"))
    for r in thr["tick"]:
        rows.append((f"generator ticks/s, batch {r['batch']:.0e}", fmt_rate(r["per_s"]), ""))
    rows.append(("compile: tick / batched solve 1e3 [s]",
                 f"{tick['compile_s']['generator_tick.jitted']:.2f} / {solve['batched'][0]['compile_new']:.2f}", ""))
    w = max(len(r[0]) for r in rows)
    print(f"  {'quantity':{w}s} | {'value':>12s} | note")
    print(f"  {'-' * w}-+-{'-' * 12}-+-{'-' * 40}")
    for a, b, c in rows:
        print(f"  {a:{w}s} | {b:>12s} | {c}")
    print(f"\ntotal script time {time.perf_counter() - t_script:.1f} s")


if __name__ == "__main__":
    main()
