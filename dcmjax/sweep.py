"""Push sweeps: maximum recoverable push per direction, for any rollout backend.

A backend evaluates a batch of cells (strategy, direction, impulse) and says which
recovered. The sweep

1. evaluates a coarse impulse grid 0, c, 2c, ... per (strategy, direction): all levels in
   one batched pass, or, with ``coarse_group = g > 0``, g levels a pass from 0 upward,
   each pass only for the (strategy, direction) pairs without a failure yet. Only the
   levels up to the first failure decide step 2, so the result is the same; g > 0 saves
   rollouts (on a CPU, time), one pass for all saves calls (on a GPU, time);
2. takes, per (strategy, direction), the last impulse of the unbroken run of recoveries
   from 0 and the first failure after it, and bisects that bracket down to
   ``resolution`` (every bisection pass is one batched call over all brackets), or, with
   ``refine="dense"`` (the GPU plan), evaluates every resolution level of every bracket in
   one batched call and takes the first failure (the same result wherever recovery is
   monotone in the impulse inside a bracket; more rollouts, one call instead of
   log2(coarse_step / resolution));
3. reports the lower end of each final bracket: the largest impulse, at that
   resolution, below which every impulse evaluated recovered.

Where recovery is not monotone in the impulse (a walking humanoid at an oblique direction
can fall at 22 N s and recover at 24-33), steps 1-2 see only the levels they probe, and
the reported maximum depends on them. ``refine="full"`` replaces both steps by one pass
over every resolution level from 0 to ``max_impulse`` and reports the last level before
the first failure: the largest J such that every impulse up to J on that grid recovers
(``max_impulse / resolution + 1`` rollouts per cell: for a GPU, or a few directions). In
every plan ``"<strategy>:largest_recovered"`` is the largest impulse that recovered among
those evaluated; above the reported maximum it marks a recovery that is not monotone.

Cells are evaluated in chunks of ``chunk`` rollouts (any grid fits in memory) and each
finished cell is appended to ``cells.jsonl`` in the output folder at once; a sweep that
is killed and restarted with the same configuration reloads those cells and does not
evaluate them again. Backends are deterministic, so the same configuration gives the
same numbers.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from typing import Callable, Iterable, Sequence

import numpy as np

# strategy -> the backend's strategy column: 0 ankle only, 1 ankle + stepping, 2 ankle +
# stepping + step-timing adaptation (a backend decodes v as stepping = min(v, 1), timing on
# where v > 1.5; see dcmjax.timing)
STRATEGIES = {"ankle": 0.0, "ankle+step": 1.0, "ankle+step+timing": 2.0}


@dataclasses.dataclass(frozen=True)
class SweepConfig:
    """Grid of a push sweep. Impulses in N s, angles in degrees (0 = +x forward, 90 = +y left)."""

    directions: int = 36
    max_impulse: float = 80.0
    coarse_step: float = 8.0
    resolution: float = 1.0
    strategies: tuple = ("ankle", "ankle+step")
    chunk: int = 4096
    coarse_group: int = 0  # 0: every coarse level in one pass; g > 0: g levels a pass (same result)
    # "bisect": one bracket midpoint a pass; "dense": every level of every bracket in one
    # pass; "full": every resolution level of every cell in one pass (no coarse grid)
    refine: str = "bisect"

    def validate(self) -> "SweepConfig":
        if int(self.directions) < 1:
            raise ValueError(f"directions: must be >= 1, got {self.directions}")
        for name in ("max_impulse", "coarse_step", "resolution"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name}: must be a finite number > 0, got {v!r}")
        if self.coarse_step > self.max_impulse:
            raise ValueError(f"coarse_step: must be <= max_impulse ({self.max_impulse}), got {self.coarse_step}")
        if self.resolution > self.coarse_step:
            raise ValueError(f"resolution: must be <= coarse_step ({self.coarse_step}), got {self.resolution}")
        if not self.strategies or any(s not in STRATEGIES for s in self.strategies):
            raise ValueError(f"strategies: each must be one of {sorted(STRATEGIES)}, got {self.strategies}")
        if int(self.chunk) < 1:
            raise ValueError(f"chunk: must be >= 1, got {self.chunk}")
        if int(self.coarse_group) < 0:
            raise ValueError(f"coarse_group: must be >= 0, got {self.coarse_group}")
        if self.refine not in ("bisect", "dense", "full"):
            raise ValueError(f"refine: 'bisect', 'dense' or 'full', got {self.refine!r}")
        return self

    def directions_deg(self) -> np.ndarray:
        return np.arange(int(self.directions)) * (360.0 / int(self.directions))

    def coarse_impulses(self) -> np.ndarray:
        """The first pass's levels: 0, coarse_step, ... <= max_impulse (with ``refine="full"``
        every resolution level, the whole grid)."""
        step = self.resolution if self.refine == "full" else self.coarse_step
        k = int(math.floor(self.max_impulse / step + 1e-9))
        return np.arange(k + 1) * float(step)


Cell = tuple  # (strategy, direction_deg, impulse[, push_time_s])


def _key(strategy: str, direction: float, impulse: float, push_time: float | None = None) -> tuple:
    k = (strategy, round(float(direction), 6), round(float(impulse), 6))
    return k if push_time is None else k + (round(float(push_time), 6),)


def _record_key(rec: dict) -> tuple:
    return _key(rec["strategy"], rec["direction_deg"], rec["impulse"], rec.get("push_time_s"))


class CellStore:
    """Finished cells, in memory and appended to a JSON-lines file as they finish."""

    def __init__(self, path: str | None, fingerprint: dict):
        self.path = path
        self.cells: dict = {}
        self.fingerprint = json.dumps(fingerprint, sort_keys=True)
        if path and os.path.exists(path):
            with open(path) as f:
                lines = f.read().splitlines()
            if lines and json.loads(lines[0]).get("fingerprint") == self.fingerprint:
                for line in lines[1:]:
                    try:
                        rec = json.loads(line)
                    except json.JSONDecodeError:  # a line cut by a kill
                        continue
                    self.cells[_record_key(rec)] = rec
            else:
                os.replace(path, path + ".stale")
        if path and not os.path.exists(path):
            os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
            with open(path, "w") as f:
                f.write(json.dumps({"fingerprint": self.fingerprint}) + "\n")

    def missing(self, cells: Iterable[Cell]) -> list:
        seen, out = set(), []
        for c in cells:
            k = _key(*c)
            if k not in self.cells and k not in seen:
                seen.add(k)
                out.append(c)
        return out

    def add(self, records: Sequence[dict]) -> None:
        for r in records:
            self.cells[_record_key(r)] = r
        if self.path:
            with open(self.path, "a") as f:
                for r in records:
                    f.write(json.dumps(r) + "\n")
                f.flush()
                os.fsync(f.fileno())

    def recovered(self, strategy, direction, impulse, push_time=None) -> bool:
        return bool(self.cells[_key(strategy, direction, impulse, push_time)]["recovered"])


def evaluate(store: CellStore, cells: list, backend, chunk: int, progress: Callable | None = None) -> None:
    """Evaluate the cells the store lacks, ``chunk`` at a time, saving each chunk."""
    todo = store.missing(cells)
    for s in range(0, len(todo), chunk):
        part = todo[s : s + chunk]
        strat = np.array([STRATEGIES[c[0]] for c in part])
        dirs = np.deg2rad(np.array([c[1] for c in part], dtype=float))
        imp = np.array([c[2] for c in part], dtype=float)
        if len(part[0]) > 3:
            out = backend.evaluate(strat, dirs, imp, np.array([c[3] for c in part], dtype=float))
        else:
            out = backend.evaluate(strat, dirs, imp)
        recs = []
        for j, c in enumerate(part):
            rec = {"strategy": c[0], "direction_deg": float(c[1]), "impulse": float(c[2])}
            if len(c) > 3:
                rec["push_time_s"] = float(c[3])
            rec.update({k: _jsonable(v[j]) for k, v in out.items()})
            recs.append(rec)
        store.add(recs)
        if progress:
            progress(len(part))


def _jsonable(x):
    x = np.asarray(x)
    if x.dtype == bool:
        return bool(x)
    v = float(x) if x.ndim == 0 else [float(e) for e in x.ravel()]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def run_sweep(cfg: SweepConfig, backend, out_dir: str | None = None, progress_factory=None,
              fingerprint: dict | None = None, push_times=None):
    """Run the sweep; returns a dict ``{strategy: (D,) max recoverable impulse [N s]}``
    plus ``"directions_deg"`` and ``"saturated"`` (True where even ``max_impulse`` recovered).

    ``push_times``: optional (P,) push start times [s, relative to the pushed single
    support]: every (strategy, direction) is then swept at every push time, all in the same
    batched passes (``backend.evaluate`` gets a 4th column), and each result is (P, D).

    ``progress_factory(total)``: a tqdm-like bar over the sweep's **passes** (coarse
    passes, then bisection passes or the one dense pass), whose number is known from the
    start; each pass's rollouts and their rate go in its postfix."""
    cfg.validate()
    dirs = cfg.directions_deg()
    coarse = cfg.coarse_impulses()
    fp = {"config": dataclasses.asdict(cfg), **(fingerprint or {})}
    fp["config"].pop("chunk")
    fp["config"].pop("coarse_group")  # how the cells are batched, not which results they give
    fp["config"].pop("refine")
    store = CellStore(os.path.join(out_dir, "cells.jsonl") if out_dir else None, fp)
    full = cfg.refine == "full"  # the whole grid at the final resolution is the one pass
    n_bisect = 0 if full else max(0, math.ceil(math.log2(cfg.coarse_step / cfg.resolution) - 1e-9))
    group = (0 if full else int(cfg.coarse_group)) or len(coarse)
    n_coarse_passes = math.ceil(len(coarse) / group)
    bar = progress_factory(n_coarse_passes + (1 if cfg.refine == "dense" else n_bisect)) if progress_factory else None
    upd = _PassCounter(bar) if bar else None
    times = [None] if push_times is None else [float(t) for t in push_times]
    # a group: (strategy, direction[, push time]); its cells: (strategy, direction, impulse[, push time])
    groups = [(s, d) if t is None else (s, d, t) for t in times for s in cfg.strategies for d in dirs]
    cell = lambda g, j: (g[0], g[1], float(j)) + g[2:]
    ok = lambda g, j: store.recovered(*cell(g, j))
    run = lambda gj: evaluate(store, [cell(g, j) for g, j in gj], backend, cfg.chunk, upd)

    pending = list(groups)
    for p, start in enumerate(range(0, len(coarse), group)):
        levels = coarse[start : start + group]
        run([(g, j) for g in pending for j in levels])
        if upd:
            upd.end_pass()
        pending = [g for g in pending if all(ok(g, j) for j in levels)]
        if not pending:
            if upd:
                upd.end_pass(n_coarse_passes - p - 1)  # the passes above a failure everywhere: nothing to do
            break
    lo, hi = {}, {}
    for g in groups:
        k = 0  # the first failing coarse level (every level below it was evaluated)
        while k < len(coarse) and ok(g, coarse[k]):
            k += 1
        lo[g] = coarse[k - 1] if k > 0 else 0.0
        hi[g] = coarse[k] if k < len(coarse) else None
        if k == 0:  # even a zero push fails: nothing is recoverable
            lo[g], hi[g] = 0.0, 0.0
    if cfg.refine == "dense":  # every resolution level inside every bracket, in one pass
        inner = {g: _levels(lo[g], hi[g], cfg.resolution) for g in groups if hi[g] is not None}
        run([(g, j) for g, js in inner.items() for j in js])
        for g, js in inner.items():
            for j in js:  # the first failure closes the bracket, as bisection's would (monotone case)
                if not ok(g, j):
                    hi[g] = j
                    break
                lo[g] = j
        if upd:
            upd.end_pass()
        n_bisect = 0
    for _ in range(n_bisect):
        mids = {g: _snap(0.5 * (lo[g] + hi[g]), cfg.resolution, lo[g], hi[g]) for g in groups
                if hi[g] is not None and hi[g] - lo[g] > cfg.resolution + 1e-9}
        run(list(mids.items()))
        if upd:
            upd.end_pass()
        for g, m in mids.items():
            if ok(g, m):
                lo[g] = m
            else:
                hi[g] = m
    if bar:
        bar.close()
    out = {"directions_deg": dirs}
    largest = _largest_recovered(store)
    shape = lambda vals: np.array(vals).reshape(len(dirs)) if push_times is None else np.array(vals).reshape(
        len(times), len(dirs))
    for s in cfg.strategies:
        gs = [g for g in groups if g[0] == s]
        out[s] = shape([lo[g] for g in gs])
        out[s + ":saturated"] = shape([hi[g] is None for g in gs])
        out[s + ":largest_recovered"] = shape([largest.get(_group_key(g), 0.0) for g in gs])
    if push_times is not None:
        out["push_times_s"] = np.array(times)
    out["cells"] = store.cells
    return out


def _group_key(group: tuple) -> tuple:
    """The store's key of ``group`` (strategy, direction[, push time]) without the impulse."""
    k = _key(group[0], group[1], 0.0, *group[2:])
    return k[:2] + k[3:]


def _largest_recovered(store: CellStore) -> dict:
    """``{group key: the largest impulse that recovered among its evaluated cells}``, one
    pass over the store (groups with no recovery are absent)."""
    best = {}
    for k, rec in store.cells.items():
        if rec["recovered"]:
            g = k[:2] + k[3:]
            best[g] = max(best.get(g, 0.0), k[2])
    return best


def _levels(lo, hi, res):
    """The resolution levels strictly inside (lo, hi)."""
    k = int(math.floor((hi - lo) / res + 1e-9))
    return [float(lo + i * res) for i in range(1, k) if lo + i * res < hi - 1e-9]


def _snap(x, res, lo, hi):
    """Round the midpoint to the resolution grid, staying strictly inside (lo, hi)."""
    m = lo + max(1, round((x - lo) / res)) * res
    return float(min(m, hi - res)) if hi - lo > res else float(x)


class _PassCounter:
    """Counts the rollouts of each pass for a bar whose steps are passes."""

    def __init__(self, bar):
        import time

        self.bar, self.rollouts, self.clock, self.t0 = bar, 0, time.perf_counter, time.perf_counter()

    def __call__(self, n: int) -> None:  # a chunk of n rollouts finished
        self.rollouts += n
        dt = self.clock() - self.t0
        if hasattr(self.bar, "set_postfix_str"):
            self.bar.set_postfix_str(f"{self.rollouts} rollouts, {self.rollouts / max(dt, 1e-9):.0f} rollouts/s")

    def end_pass(self, n: int = 1) -> None:
        if n > 0:
            self.bar.update(n)


def write_results(out_dir: str, cfg: SweepConfig, result: dict, bound: np.ndarray | None, extra_config: dict,
                  extra_bounds: dict | None = None) -> dict:
    """Write ``results.json`` and ``results.csv``; returns the JSON document.

    ``extra_bounds``: ``{name: (D,) array}`` written as ``name`` in the JSON (e.g.
    ``bound_timing_ns``) and as a CSV column."""
    extra_bounds = {k: np.asarray(v) for k, v in (extra_bounds or {}).items()}
    os.makedirs(out_dir, exist_ok=True)
    doc = {
        "config": {**dataclasses.asdict(cfg), **extra_config},
        "directions_deg": [float(d) for d in result["directions_deg"]],
        "max_push_ns": {s: [float(v) for v in result[s]] for s in cfg.strategies},
        "saturated": {s: [bool(v) for v in result[s + ":saturated"]] for s in cfg.strategies},
        "largest_recovered_ns": {s: [float(v) for v in result[s + ":largest_recovered"]] for s in cfg.strategies
                                 if s + ":largest_recovered" in result},
        "bound_ns": None if bound is None else [float(v) for v in bound],
        **{k: [float(x) for x in v] for k, v in extra_bounds.items()},
    }
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(doc, f, indent=1)
    with open(os.path.join(out_dir, "results.csv"), "w") as f:
        cols = list(cfg.strategies) + (["bound"] if bound is not None else []) + [
            k[: -len("_ns")] if k.endswith("_ns") else k for k in extra_bounds]
        f.write("direction_deg," + ",".join(cols) + "\n")
        for k, d in enumerate(result["directions_deg"]):
            vals = [result[s][k] for s in cfg.strategies] + ([bound[k]] if bound is not None else []) + [
                v[k] for v in extra_bounds.values()]
            f.write(f"{d:g}," + ",".join(f"{v:.4g}" for v in vals) + "\n")
    return doc
