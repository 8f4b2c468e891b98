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

This module parses the command line and prints the report; the measurements are in
:mod:`experiments.bench_core_solve` (section 1) and :mod:`experiments.bench_core_tick`
(2, 3, 5), on the inputs of :mod:`experiments.bench_core_problems`, the baseline of
:mod:`experiments.bench_core_baseline` and the helpers of :mod:`experiments.bench_core_timing`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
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

import dcmjax  # noqa: E402

# the measurements (their modules read the dtype set above); every public name re-exported
from experiments.bench_core_baseline import baseline_checked, baseline_step_adjustment  # noqa: E402,F401
from experiments.bench_core_problems import (  # noqa: E402,F401
    DTYPE,
    on_device,
    robot_batch,
    solve_batch,
    solve_problem,
    tick_problem,
    walking_times,
)
from experiments.bench_core_solve import batched, calibrate, measure_solve, measure_solve_latency  # noqa: E402,F401
from experiments.bench_core_solve import measure_solve_sync_child  # noqa: E402,F401
from experiments.bench_core_tick import measure_throughput, measure_tick, profile_stages  # noqa: E402,F401
from experiments.bench_core_tick import measure_tick_sync_child  # noqa: E402,F401
from experiments.bench_core_timing import count_thunks, first_call, latency, med_p90_us  # noqa: E402,F401
from experiments.bench_core_timing import run_sync_child, wall  # noqa: E402,F401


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
        ("floor R: floor S2 plus one reduction (min over 8 lanes)", "floor_reduce", None),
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
    fl, red = r["flops"], r.get("reductions", {})
    lt = r["latency_us"]
    reduce_us = lt["floor_reduce"][0] - lt["floor_fast_out"][0]
    print("  what bounds one call: (1) JAX's dispatch with these arguments (the floors). (2) XLA:CPU runs each")
    print("  kernel of the compiled program as a thunk of its own, at the per-kernel cost above, and a reduction")
    print(f"  op far dearer: floor R - floor S2 = {reduce_us:.1f} us for one min over 8 lanes (argmin, any, jnp.select's")
    print(f"  argmax are such ops). The fast path has {red.get('fast', '?')} (the general solve {red.get('new_jit', '?')}): "
          "it tabulates the ankle set's")
    print("  merge for the constant foot and walks the lanes with a chain of where (dcmjax.ankle_fast); the")
    print("  general solve merges the edges by rank for any traced foot.")
    print("  (3) XLA's CPU client hands a program whose cost model counts >= 1000 flops to a worker thread; the fast")
    print(f"  path counts {fl['fast']:.0f} by jax's cost_analysis (the general solve {fl['new_jit']:.0f}); what the "
          "hand-off costs is async - sync above.")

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
    for bsz, n_dev, v in r.get("sharded", []):
        print(f"  batch {bsz} sharded over {n_dev} devices (dcmjax.shard): {fmt_rate(v)} solves/s")
    for bsz, n_dev, v in r.get("sharded_fast", []):
        print(f"  batch {bsz} sharded over {n_dev} devices, the fast path (make_step_adjustment): {fmt_rate(v)} solves/s")
    best = best_solves_per_s(r)
    print(f"  best: {fmt_rate(best)} solves/s; goal 1e7 on {os.cpu_count()} cores: "
          f"{'MET' if best >= GOAL_SOLVES_PER_S else 'NOT met'} ({best / GOAL_SOLVES_PER_S:.2g}x of it)")

    cal, cost = r["calibration"], r["cost_per_solve"]
    print("  what bounds the batched rate (XLA's cost model of the vmapped program, per solve):")
    labels = {"old": "baseline", "new": "new", "fast": "fast"}
    for k in [k for k in labels if k in cost]:
        c = cost[k]
        print(f"    {labels[k]:8s}: {c['flops']:.0f} flop, {c['transcendentals']:.0f} "
              f"transcendentals, {c['bytes accessed']:.0f} B read and written by its {c['kernels']} kernels")
    # the ceilings of the program that gave the best rate
    fast_best = max([v for _, _, v in r.get("sharded_fast", [])], default=0.0)
    k_best = "fast" if "fast" in cost and fast_best >= best else "new"
    c = cost[k_best]
    comp = cal["flops"] / c["flops"]
    dram, cache = cal["dram"] / c["bytes accessed"], cal["cache"] / c["bytes accessed"]
    print(f"    this CPU under XLA: {cal['flops'] / 1e9:.1f} GFLOP/s on a fused multiply-add chain; reads at "
          f"{cal['dram'] / 1e9:.1f} GB/s from memory, {cal['cache'] / 1e9:.1f} GB/s from cache")
    print(f"    ceilings for the {labels[k_best]} program (the best rate's): compute {fmt_rate(comp)} solves/s; "
          f"traffic between kernels {fmt_rate(dram)} solves/s through memory, {fmt_rate(cache)} through cache")
    print(f"    measured best {fmt_rate(best)} solves/s: {best / comp:.0%} of the compute ceiling, "
          f"{best / cache:.0%} of the cache one ({best * c['flops'] / 1e9:.2f} GFLOP/s sustained)")
    print(f"    10^7 solves/s would need {1e7 * c['flops'] / 1e9:.0f} GFLOP/s and "
          f"{1e7 * c['bytes accessed'] / 1e9:.0f} GB/s between kernels")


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


def best_solves_per_s(solve: dict) -> float:
    """The best batched rate of section 1: one jit(vmap), chunked calls, or sharded (the
    general solve or the fast path)."""
    rates = [row["per_s_new"] for row in solve["batched"]] + [v for _, _, v in solve["chunk_sweep"]]
    return max(rates + [v for key in ("sharded", "sharded_fast") for _, _, v in solve.get(key, [])])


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
    solve = measure_solve(ARGS.quick, ARGS.chunk, not ARGS.no_sync_child, ARGS.x64)
    print_solve(solve)
    if ARGS.solve_only:
        print(f"\ntotal script time {time.perf_counter() - t_script:.1f} s")
        return

    # 2. tick latency ---------------------------------------------------------------------
    print("\n[2] single-tick latency (per call, block_until_ready, device-resident inputs)")
    tick = measure_tick(ARGS.quick)
    sync = None if ARGS.no_sync_child else measure_tick_sync_child(ARGS.quick, ARGS.x64)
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
    best_rate = best_solves_per_s(solve)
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
