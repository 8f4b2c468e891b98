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
   ``resolution`` (every bisection pass is one batched call over all brackets);
3. reports the lower end of each final bracket: the largest impulse, at that
   resolution, below which every impulse evaluated recovered.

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

STRATEGIES = {"ankle": 0.0, "ankle+step": 1.0}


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
        return self

    def directions_deg(self) -> np.ndarray:
        return np.arange(int(self.directions)) * (360.0 / int(self.directions))

    def coarse_impulses(self) -> np.ndarray:
        k = int(math.floor(self.max_impulse / self.coarse_step + 1e-9))
        return np.arange(k + 1) * float(self.coarse_step)


Cell = tuple  # (strategy, direction_deg, impulse)


def _key(strategy: str, direction: float, impulse: float) -> tuple:
    return (strategy, round(float(direction), 6), round(float(impulse), 6))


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
                    self.cells[_key(rec["strategy"], rec["direction_deg"], rec["impulse"])] = rec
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
            self.cells[_key(r["strategy"], r["direction_deg"], r["impulse"])] = r
        if self.path:
            with open(self.path, "a") as f:
                for r in records:
                    f.write(json.dumps(r) + "\n")
                f.flush()
                os.fsync(f.fileno())

    def recovered(self, strategy, direction, impulse) -> bool:
        return bool(self.cells[_key(strategy, direction, impulse)]["recovered"])


def evaluate(store: CellStore, cells: list, backend, chunk: int, progress: Callable | None = None) -> None:
    """Evaluate the cells the store lacks, ``chunk`` at a time, saving each chunk."""
    todo = store.missing(cells)
    for s in range(0, len(todo), chunk):
        part = todo[s : s + chunk]
        strat = np.array([STRATEGIES[c[0]] for c in part])
        dirs = np.deg2rad(np.array([c[1] for c in part], dtype=float))
        imp = np.array([c[2] for c in part], dtype=float)
        out = backend.evaluate(strat, dirs, imp)
        recs = []
        for j, c in enumerate(part):
            rec = {"strategy": c[0], "direction_deg": float(c[1]), "impulse": float(c[2])}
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


def run_sweep(cfg: SweepConfig, backend, out_dir: str | None = None, progress_factory=None, fingerprint: dict | None = None):
    """Run the sweep; returns a dict ``{strategy: (D,) max recoverable impulse [N s]}``
    plus ``"directions_deg"`` and ``"saturated"`` (True where even ``max_impulse`` recovered)."""
    cfg.validate()
    dirs = cfg.directions_deg()
    coarse = cfg.coarse_impulses()
    fp = {"config": dataclasses.asdict(cfg), **(fingerprint or {})}
    fp["config"].pop("chunk")
    fp["config"].pop("coarse_group")  # how the cells are batched, not which results they give
    store = CellStore(os.path.join(out_dir, "cells.jsonl") if out_dir else None, fp)
    n_bisect = max(0, math.ceil(math.log2(cfg.coarse_step / cfg.resolution) - 1e-9))
    total = len(cfg.strategies) * len(dirs) * (len(coarse) + n_bisect)
    bar = progress_factory(total) if progress_factory else None
    upd = bar.update if bar else None

    group = int(cfg.coarse_group) or len(coarse)
    pending = [(s, d) for s in cfg.strategies for d in dirs]
    for start in range(0, len(coarse), group):
        levels = coarse[start : start + group]
        evaluate(store, [(s, d, j) for s, d in pending for j in levels], backend, cfg.chunk, upd)
        pending = [(s, d) for s, d in pending if all(store.recovered(s, d, j) for j in levels)]
        if not pending:
            break
    lo, hi = {}, {}
    for s in cfg.strategies:
        for d in dirs:
            k = 0  # the first failing coarse level (every level below it was evaluated)
            while k < len(coarse) and store.recovered(s, d, coarse[k]):
                k += 1
            lo[(s, d)] = coarse[k - 1] if k > 0 else 0.0
            hi[(s, d)] = coarse[k] if k < len(coarse) else None
            if k == 0:  # even a zero push fails: nothing is recoverable
                lo[(s, d)], hi[(s, d)] = 0.0, 0.0
    for _ in range(n_bisect):
        mids = {}
        for key in lo:
            if hi[key] is not None and hi[key] - lo[key] > cfg.resolution + 1e-9:
                mids[key] = _snap(0.5 * (lo[key] + hi[key]), cfg.resolution, lo[key], hi[key])
        evaluate(store, [(s, d, m) for (s, d), m in mids.items()], backend, cfg.chunk, upd)
        for (s, d), m in mids.items():
            if store.recovered(s, d, m):
                lo[(s, d)] = m
            else:
                hi[(s, d)] = m
    if bar:
        if hasattr(bar, "total") and hasattr(bar, "n"):
            bar.total = bar.n  # the total was an upper bound (coarse levels past a failure are skipped)
        bar.close()
    out = {"directions_deg": dirs}
    for s in cfg.strategies:
        out[s] = np.array([lo[(s, d)] for d in dirs])
        out[s + ":saturated"] = np.array([hi[(s, d)] is None for d in dirs])
    out["cells"] = store.cells
    return out


def _snap(x, res, lo, hi):
    """Round the midpoint to the resolution grid, staying strictly inside (lo, hi)."""
    m = lo + max(1, round((x - lo) / res)) * res
    return float(min(m, hi - res)) if hi - lo > res else float(x)


def write_results(out_dir: str, cfg: SweepConfig, result: dict, bound: np.ndarray | None, extra_config: dict) -> dict:
    """Write ``results.json`` and ``results.csv``; returns the JSON document."""
    os.makedirs(out_dir, exist_ok=True)
    doc = {
        "config": {**dataclasses.asdict(cfg), **extra_config},
        "directions_deg": [float(d) for d in result["directions_deg"]],
        "max_push_ns": {s: [float(v) for v in result[s]] for s in cfg.strategies},
        "saturated": {s: [bool(v) for v in result[s + ":saturated"]] for s in cfg.strategies},
        "bound_ns": None if bound is None else [float(v) for v in bound],
    }
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(doc, f, indent=1)
    with open(os.path.join(out_dir, "results.csv"), "w") as f:
        cols = list(cfg.strategies) + (["bound"] if bound is not None else [])
        f.write("direction_deg," + ",".join(cols) + "\n")
        for k, d in enumerate(result["directions_deg"]):
            vals = [result[s][k] for s in cfg.strategies] + ([bound[k]] if bound is not None else [])
            f.write(f"{d:g}," + ",".join(f"{v:.4g}" for v in vals) + "\n")
    return doc
