"""Timing helpers of the core benchmark (:mod:`experiments.bench_core`): the first call,
per-call latency of cases timed interleaved, the median wall time, the top-level ops of a
compiled program, and one section of the benchmark re-run in a child process with
synchronous CPU dispatch."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import jax
import numpy as np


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


def count_reductions(jitted, *args) -> int:
    """Reduction ops (``reduce``, ``reduce-window``) in the compiled program, fused or not."""
    import re

    text = jitted.lower(*args).compile().as_text()
    return len(re.findall(r"^\s*(?:ROOT )?%\S+ = [^=]*? reduce(?:-window)?\(", text, flags=re.M))


def run_sync_child(section_flag: str, quick: bool, x64: bool):
    """Run one section of this benchmark in a child process with synchronous CPU dispatch;
    returns the JSON it prints last (None, reported, if the child fails). ``quick``, ``x64``:
    passed on as ``--quick``, ``--x64``."""
    cmd = [sys.executable, "-m", "experiments.bench_core", section_flag, "--sync-dispatch"]
    cmd += ["--quick"] * quick + ["--x64"] * x64
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=dict(os.environ),
                             cwd=os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    except subprocess.CalledProcessError as e:  # report, do not hide the main results
        print("  sync-dispatch child failed:\n" + e.stderr[-2000:])
        return None
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("JSON ")][-1]
    return json.loads(line[5:])
