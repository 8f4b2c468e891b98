"""Spread a sweep's rollouts over every local device, and over several hosts.

**One host, all its devices.** :func:`shard_batch` takes a function already vmapped
over the leading axis of some of its arguments and jits it with those arguments and
every output laid out ``NamedSharding(mesh, P("batch"))`` over :func:`batch_mesh` (a
1-D mesh of all local devices); the other arguments (parameters) are replicated. The
batch is padded up to a multiple of the device count (with copies of its last entry)
and the padding is sliced off again. Each rollout is computed independently, so the
results equal a one-device run of the same grid; on one device (the CPU) nothing
changes. :class:`dcmjax.sim.LipSweepBackend` uses it, so ``run_sweep`` shards with no
change to how it is called. Try it on the CPU with virtual devices::

    XLA_FLAGS=--xla_force_host_platform_device_count=4 python -m experiments.fig5_polar_sweep

**Several hosts.** JAX's own multi-process runtime, no scheduler of ours: start the same
program once per host; each calls ``jax.distributed.initialize`` first (before importing
dcmjax, which creates arrays at import), then :func:`sweep_multihost` wraps the backend
in :class:`ProcessSplitBackend`: every batched call of the sweep is cut into
``jax.process_count()`` contiguous parts (:func:`process_slice`), each process
evaluates its part on its own local devices (sharded as above), and the parts are
gathered with ``jax.experimental.multihost_utils.process_allgather`` so every process
sees the whole batch. The sweep's bisection needs every result of a pass before the
next, so the gather happens per batched call; all processes then take the same
decisions, and process 0 alone writes ``results.json`` / ``results.csv``. On host ``i``
of ``N`` (host 0 runs the coordinator; the port is any free one, the same everywhere)::

    NUM_PROCESSES=N PROCESS_ID=i COORDINATOR=host0.example:12355 python - <<'EOF'
    import os, jax
    jax.distributed.initialize(coordinator_address=os.environ["COORDINATOR"],
                               num_processes=int(os.environ["NUM_PROCESSES"]),
                               process_id=int(os.environ["PROCESS_ID"]))
    from dcmjax import shard
    from dcmjax.sim import LipSweepBackend
    from dcmjax.sweep import SweepConfig
    shard.sweep_multihost(SweepConfig(directions=36, max_impulse=80.0, coarse_step=8.0),
                          LipSweepBackend(), "out/fig5")
    EOF

(under Slurm or Open MPI, plain ``jax.distributed.initialize()`` detects all three).
``out/fig5/results.json`` comes from process 0; each process keeps its own resume file
``out/fig5/process<i>/cells.jsonl`` (all hold the same cells). To resume after a kill, give every process the same cells
first (copy the shortest of those files over the others: a process can be at most one
chunk ahead), then start all processes again. For a fixed list of cells (no
bisection), take ``cells[process_slice(len(cells))]`` on each process and merge the
per-process record lists with :func:`gather_records`.
"""

from __future__ import annotations

import io
import json
import os
import threading
from typing import Callable, Sequence

import jax
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from .aot import ExportedJit

AXIS = "batch"


def batch_mesh(devices: Sequence | None = None) -> Mesh:
    """A 1-D mesh, axis ``"batch"``, over ``devices`` (default: all local devices)."""
    devices = list(jax.local_devices() if devices is None else devices)
    if not devices:
        raise ValueError("devices: need at least one device")
    return Mesh(np.asarray(devices, dtype=object), (AXIS,))


def round_up(k: int, multiple: int) -> int:
    """The smallest multiple of ``multiple`` that is >= ``k``."""
    return -(-int(k) // int(multiple)) * int(multiple)


def pad_rows(leaf, size: int) -> np.ndarray:
    """``leaf`` (k, ...) as a NumPy array of ``size`` >= k rows, padded with copies of its last
    row (zeros when k = 0): the rows a batch gains to fill every device."""
    leaf = np.asarray(leaf)
    k = len(leaf)
    if size <= k:
        return leaf
    fill = leaf[-1:] if k else np.zeros((1,) + leaf.shape[1:], leaf.dtype)
    return np.concatenate([leaf, np.repeat(fill, size - k, axis=0)])


class ShardedBatch:
    """What :func:`shard_batch` returns. ``self(*args)`` gives the outputs of ``fn``
    for the real batch; :meth:`padded` also returns the padded, still sharded outputs."""

    def __init__(self, fn: Callable, mesh: Mesh, in_axes: Sequence, export_key: str | None = None,
                 name: str = "batch"):
        if any(a not in (0, None) for a in in_axes):
            raise ValueError(f"in_axes: each must be 0 (batched) or None (broadcast), got {in_axes}")
        self.fn, self.mesh, self.in_axes = fn, mesh, tuple(in_axes)
        self.n_devices = int(mesh.devices.size)
        self.batched = NamedSharding(mesh, P(AXIS))
        self.replicated = NamedSharding(mesh, P())
        shardings = tuple(self.batched if a == 0 else self.replicated for a in self.in_axes)
        # the jitted function over arguments already placed (batched ones a multiple of
        # n_devices long, laid out ``self.batched``; the rest ``self.replicated``); with an
        # ``export_key`` its programs are kept on disk (dcmjax.aot: a warm run skips the trace)
        self.jitted = ExportedJit(fn, shardings, self.batched, export_key, name)
        # callers may run pieces of a batch from several threads (a CPU sweep does): the first
        # call of each batch size traces and compiles under a lock, so it happens once
        self._compiled_sizes: set = set()
        self._compile_lock = threading.Lock()

    def _batch_size(self, args) -> int:
        sizes = {np.shape(leaf)[0] for a, x in zip(self.in_axes, args) if a == 0 for leaf in jax.tree_util.tree_leaves(x)}
        if len(sizes) != 1:
            raise ValueError(f"batched arguments: need one common leading size, got {sorted(sizes)}")
        return sizes.pop()

    def padded(self, *args):
        """``(outputs over the padded batch, sharded; k real entries)``."""
        if len(args) != len(self.in_axes):
            raise TypeError(f"expected {len(self.in_axes)} arguments, got {len(args)}")
        k = self._batch_size(args)
        size = round_up(max(k, 1), self.n_devices)
        pad = lambda leaf: jax.device_put(pad_rows(leaf, size), self.batched)
        placed = [jax.tree_util.tree_map(pad, x) if a == 0 else jax.device_put(x, self.replicated)
                  for a, x in zip(self.in_axes, args)]
        if size in self._compiled_sizes:
            return self.jitted(*placed), k
        with self._compile_lock:
            out = self.jitted(*placed)
            self._compiled_sizes.add(size)
        return out, k

    def __call__(self, *args):
        out, k = self.padded(*args)
        if k == round_up(max(k, 1), self.n_devices):
            return out
        return jax.tree_util.tree_map(lambda a: a[:k], out)


def shard_batch(fn: Callable, mesh: Mesh | None = None, in_axes: Sequence = (0,), export_key: str | None = None,
                name: str = "batch") -> ShardedBatch:
    """Jit ``fn`` (already vmapped over the leading axis of the arguments whose
    ``in_axes`` entry is 0; ``None`` marks broadcast arguments, e.g. parameters) with
    the batched arguments and all outputs sharded over ``mesh`` (default
    :func:`batch_mesh`) along axis ``"batch"`` and the rest replicated. Batches of any
    size work: they are padded to a multiple of the device count and cut back.
    ``export_key``: the digest of everything ``fn`` closes over; with it, the compiled
    programs are exported to disk under ``name`` and read back by later runs
    (:class:`dcmjax.aot.ExportedJit`)."""
    return ShardedBatch(fn, batch_mesh() if mesh is None else mesh, in_axes, export_key, name)


# ----------------------------------------------------------------- several hosts


def process_slice(n: int, index: int | None = None, count: int | None = None) -> slice:
    """This process's contiguous part ``[start, stop)`` of ``n`` items: part ``index``
    (default ``jax.process_index()``) of ``count`` (default ``jax.process_count()``),
    parts differing in size by at most one, in process order."""
    index = jax.process_index() if index is None else int(index)
    count = jax.process_count() if count is None else int(count)
    return slice(n * index // count, n * (index + 1) // count)


def _allgather_bytes(data: bytes) -> list:
    """Every process's ``data``, in process order (through ``process_allgather``)."""
    if jax.process_count() == 1:
        return [data]
    from jax.experimental import multihost_utils as mh

    sizes = np.asarray(mh.process_allgather(np.asarray([len(data)], np.int32))).reshape(-1)
    buf = np.zeros(int(sizes.max()), np.uint8)
    buf[: len(data)] = np.frombuffer(data, np.uint8)
    rows = np.asarray(mh.process_allgather(buf))
    return [rows[i, : int(s)].tobytes() for i, s in enumerate(sizes)]


def gather_records(records: Sequence[dict]) -> list:
    """Concatenate every process's list of JSON-able records, in process order; every
    process gets the whole list (write it from process 0)."""
    parts = _allgather_bytes(json.dumps(list(records)).encode())
    return [r for p in parts for r in json.loads(p.decode())]


def _gather_arrays(arrays: dict) -> dict:
    """Concatenate every process's ``{name: (k_i, ...) array}`` along axis 0, exactly
    (sent as ``.npz`` bytes, so dtypes survive whatever ``jax_enable_x64`` says)."""
    buf = io.BytesIO()
    np.savez(buf, **{k: np.asarray(v) for k, v in arrays.items()})
    parts = [np.load(io.BytesIO(b)) for b in _allgather_bytes(buf.getvalue())]
    return {k: np.concatenate([p[k] for p in parts]) for k in arrays}


class ProcessSplitBackend:
    """A sweep backend spread over the processes of ``jax.distributed``: every process
    calls ``evaluate`` with the same batch (as ``run_sweep`` does, being
    deterministic), evaluates its :func:`process_slice` of it with ``inner`` and gets
    the whole batch's results back. With one process it is ``inner`` itself."""

    def __init__(self, inner):
        self.inner = inner

    def evaluate(self, *columns) -> dict:
        """(B,) columns: stepping, directions, impulses[, push times] (the sweep's protocol)."""
        columns = [np.asarray(a) for a in columns]
        sl = process_slice(len(columns[0]))
        if jax.process_count() == 1:
            return self.inner.evaluate(*columns)
        empty = sl.stop == sl.start
        if empty:  # evaluate one cell for the keys and dtypes, then drop it
            sl = slice(0, 1)
        out = self.inner.evaluate(*(c[sl] for c in columns))
        if empty:
            out = {k: np.asarray(v)[:0] for k, v in out.items()}
        return _gather_arrays(out)


def sweep_multihost(cfg, backend, out_dir: str, bound=None, extra_config: dict | None = None,
                    progress_factory=None) -> dict:
    """``run_sweep`` over all processes (see the module docstring); process 0 writes
    ``out_dir/results.json`` and ``results.csv``. Returns the sweep result (on every process)."""
    from .sweep import run_sweep, write_results

    pid = jax.process_index()
    res = run_sweep(cfg, ProcessSplitBackend(backend), os.path.join(out_dir, f"process{pid}"),
                    progress_factory=progress_factory if pid == 0 else None)
    if pid == 0:
        write_results(out_dir, cfg, res, bound, dict(extra_config or {}))
    return res
