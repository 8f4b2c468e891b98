"""Batched rollouts kept on disk as exported programs (``jax.export``), so that a warm run
skips Python's trace and lowering.

JAX's persistent compilation cache keys a compiled program by its lowered HLO, so even a
warm run first traces the rollout in Python and lowers it: for the walking MJX humanoid
(about 18 000 equations a tick) that is about 6 s of every sweep's start on this project's
CPU, 7.7 s of a warm GPU sweep's first call; for the LIP about 0.8 s of a 4 s GPU sweep.
:class:`ExportedJit` is ``jax.jit(fn, in_shardings, out_shardings)`` that, for each set of
argument shapes, looks for the program in ``export_dir()/<key>.jax`` (StableHLO with its
shardings, ``Exported.serialize``) and calls that instead; after a miss it exports the
function, writes the file and calls the same exported program, so a cold run and a warm
run run the same program. XLA's compilation of it still goes through the persistent
compilation cache.

**What the key covers** (sha256): this format, the caller's ``name`` and ``key`` (the
digest of every value the function closes over: it is baked into the program), the
source of the ``dcmjax`` package (every ``.py``, ``.xml`` and ``.toml`` file in it) and
the versions of jax, jaxlib, numpy and mujoco, the platform and the kind and number of
devices, and the arguments' tree, shapes, dtypes and shardings. Values passed as
arguments are not in the key. A caller that closes over an array must put it in ``key``
(:func:`value_digest`); one that forgets it would reuse a program made for another value.

``DCMJAX_EXPORT_CACHE``: the directory (``""`` turns the cache off); default
``exported/`` in jax's compilation cache directory when that is set, else off. Files not
read for :data:`MAX_AGE_DAYS` are deleted when a new one is written (:func:`prune`).
"""

from __future__ import annotations

import hashlib
import os
import pickle
import re
import tempfile
import threading

import jax
import numpy as np

FORMAT = "dcmjax-export-1"
_SOURCE_DIGEST: str | None = None


def export_dir() -> str | None:
    """Where exported programs are kept, or None (not kept)."""
    env = os.environ.get("DCMJAX_EXPORT_CACHE")
    if env is not None:
        return env or None
    base = jax.config.jax_compilation_cache_dir
    return os.path.join(base, "exported") if base else None


def _versions() -> str:
    from importlib import metadata

    out = []
    for pkg in ("jax", "jaxlib", "numpy", "mujoco", "mujoco-mjx"):
        try:
            out.append(f"{pkg}={metadata.version(pkg)}")
        except metadata.PackageNotFoundError:
            out.append(f"{pkg}=none")
    return ";".join(out)


def source_digest() -> str:
    """sha256 of the dcmjax package's source and model files and the library versions
    (computed once per process)."""
    global _SOURCE_DIGEST
    if _SOURCE_DIGEST is None:
        root = os.path.dirname(os.path.abspath(__file__))
        h = hashlib.sha256(_versions().encode())
        paths = []
        for d, dirs, files in os.walk(root):
            dirs[:] = sorted(x for x in dirs if x != "__pycache__")
            paths += [os.path.join(d, f) for f in files if f.endswith((".py", ".xml", ".toml"))]
        for p in sorted(paths):
            h.update(os.path.relpath(p, root).encode() + b"\0")
            with open(p, "rb") as f:
                h.update(f.read() + b"\0")
        _SOURCE_DIGEST = h.hexdigest()
    return _SOURCE_DIGEST


def _no_addresses(text: str) -> str:
    """``text`` without memory addresses (``0x7f...``: a tree's static data may hold objects
    whose repr shows one, which differs from process to process)."""
    return re.sub(r"0x[0-9a-fA-F]+", "0x", text)


def value_digest(*trees) -> str:
    """sha256 of pytrees' structure and every leaf's dtype, shape and bytes (device
    arrays are copied to the host). Non-array leaves hash by ``repr``; memory addresses in
    reprs are left out, so the digest is the same in every process."""
    h = hashlib.sha256()
    for tree in trees:
        leaves, treedef = jax.tree_util.tree_flatten(tree)
        h.update(_no_addresses(str(treedef)).encode())
        for leaf in leaves:
            try:
                a = np.asarray(leaf)
            except Exception:  # noqa: BLE001 (an object without an array form)
                a = None
            if a is None or a.dtype == object:
                h.update(b"repr:" + _no_addresses(repr(leaf)).encode())
            else:
                h.update(f"{a.dtype.str}{a.shape}".encode() + np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def serialization_available() -> bool:
    """``jax.export``'s serialization needs the ``flatbuffers`` package (a dependency of
    dcmjax; without it nothing is kept on disk)."""
    try:
        import flatbuffers  # noqa: F401
    except ImportError:
        return False
    return True


MAX_AGE_DAYS = 30.0  # files not read or written for this long are deleted when a new one is written


def prune(directory: str, max_age_days: float = MAX_AGE_DAYS) -> int:
    """Delete this module's files in ``directory`` that were not read or written for
    ``max_age_days`` (each read refreshes a file's time): programs of an old source or of
    settings no longer run. Returns how many were deleted."""
    import time

    cutoff, n = time.time() - max_age_days * 86400.0, 0
    try:
        names = os.listdir(directory)
    except OSError:
        return 0
    for name in names:
        path = os.path.join(directory, name)
        if name.endswith((".jax", ".pkl")):
            try:
                if os.path.getmtime(path) < cutoff:
                    os.unlink(path)
                    n += 1
            except OSError:  # another process pruned or rewrote it
                pass
    return n


def _touch(path: str) -> None:
    try:
        os.utime(path)
    except OSError:
        pass


def _file_path(directory: str, name: str, ext: str, *parts) -> str:
    """``directory/<name>-<sha256 of this format, name, the source digest, the platform and
    parts>ext``: the one place a file's key is made."""
    h = hashlib.sha256()
    for part in (FORMAT, name, source_digest(), jax.default_backend(), *parts):
        h.update(str(part).encode() + b"\0")
    return os.path.join(directory, f"{name}-{h.hexdigest()[:32]}{ext}")


def _write_atomic(path: str, data: bytes) -> None:
    os.makedirs(os.path.dirname(path), exist_ok=True)
    prune(os.path.dirname(path))
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), prefix=".tmp-")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


class ExportedJit:
    """``jax.jit(fn, in_shardings=..., out_shardings=...)`` whose program for each set of
    argument shapes is exported to disk and read back by later runs (module docstring).

    ``in_shardings``: one sharding per positional argument (applied to all its leaves), or
    one for every argument; ``out_shardings``: one sharding for every output leaf. ``key``: digest of what ``fn``
    closes over (None: never kept on disk, a plain jit). ``self.hits`` / ``self.misses``
    count the programs read from disk / exported in this process.
    """

    def __init__(self, fn, in_shardings, out_shardings, key: str | None, name: str):
        one = isinstance(in_shardings, jax.sharding.Sharding)
        self.fn, self.in_shardings, self.out_shardings = fn, in_shardings if one else tuple(in_shardings), out_shardings
        self.key, self.name = key, name
        self.plain = jax.jit(fn, in_shardings=self.in_shardings, out_shardings=out_shardings)
        self._programs: dict = {}
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def __call__(self, *args):
        program = self._program(args)
        if program is None:
            return self.plain(*args)
        (call, out_tree), leaves = program
        return jax.tree_util.tree_unflatten(out_tree, call(*leaves))

    def _program(self, args):
        """``((jitted exported call, out_tree), leaves)`` for ``args``, or None where no
        program is kept on disk (a plain jit)."""
        directory = export_dir()
        if self.key is None or directory is None or not serialization_available():
            return None
        leaves, in_tree = jax.tree_util.tree_flatten(args)
        # the shardings follow from the tree (one per positional argument): not in the in-memory key
        sig = (in_tree, tuple((np.shape(x), str(getattr(x, "dtype", None) or np.asarray(x).dtype)) for x in leaves))
        with self._lock:
            if sig not in self._programs:
                self._programs[sig] = self._load_or_export(directory, args, leaves, in_tree, sig)
        return self._programs[sig], leaves

    def lower(self, *args) -> "LoweredProgram":
        """The program for ``args``' shapes, traced (or read from disk) and lowered here, not
        compiled: its ``compile()``, which may run in another thread (XLA compiles programs
        side by side, :mod:`dcmjax.sim.staged`), returns a function of the same arguments."""
        program = self._program(args)
        if program is None:
            return LoweredProgram(self.plain.lower(*args), None)
        (call, out_tree), leaves = program
        return LoweredProgram(call.lower(*leaves), out_tree)

    def _leaf_shardings(self, args):
        if isinstance(self.in_shardings, jax.sharding.Sharding):
            return [self.in_shardings] * len(jax.tree_util.tree_leaves(args))
        return [s for a, s in zip(args, self.in_shardings) for _ in jax.tree_util.tree_leaves(a)]

    def _load_or_export(self, directory, args, leaves, in_tree, sig):
        from jax import export

        leaf_shardings = self._leaf_shardings(args)
        devices = sorted(self.out_shardings.device_set, key=lambda d: d.id)
        path = _file_path(directory, self.name, ".jax", self.key, ",".join(d.device_kind for d in devices),
                          len(devices), repr(sig), [str(x) for x in leaf_shardings], jax.config.jax_enable_x64)
        exp = out_tree = None
        if os.path.exists(path):
            try:
                with open(path, "rb") as f:
                    out_tree, blob = pickle.load(f)
                exp = export.deserialize(bytearray(blob))
                self.hits += 1
                _touch(path)
            except Exception:  # noqa: BLE001 (a truncated or foreign file: export afresh)
                exp = None
        if exp is None:
            holder = {}

            def flat(*xs):
                out = self.fn(*jax.tree_util.tree_unflatten(in_tree, xs))
                ys, holder["tree"] = jax.tree_util.tree_flatten(out)
                return ys

            jitted = jax.jit(flat, in_shardings=tuple(leaf_shardings), out_shardings=self.out_shardings)
            exp = export.export(jitted)(*leaves)
            out_tree = holder["tree"]
            _write_atomic(path, pickle.dumps((out_tree, bytes(exp.serialize()))))
            self.misses += 1
        call = jax.jit(exp.call, in_shardings=tuple(leaf_shardings), out_shardings=self.out_shardings)
        return call, out_tree


class LoweredProgram:
    """What :meth:`ExportedJit.lower` returns: ``compile()`` -> a function of the lowered
    arguments (the same pytrees) returning the outputs' pytree."""

    def __init__(self, lowered, out_tree):
        self.lowered, self.out_tree = lowered, out_tree

    def compile(self):
        compiled = self.lowered.compile()
        if self.out_tree is None:  # a plain jit's lowering keeps its own trees
            return compiled
        out_tree = self.out_tree
        return lambda *args: jax.tree_util.tree_unflatten(out_tree, compiled(*jax.tree_util.tree_leaves(args)))


def cached_jit(fn, key: str | None, name: str, device=None) -> ExportedJit:
    """:class:`ExportedJit` of ``fn`` on one device (default: this process's first), every
    argument and output placed there."""
    sharding = jax.sharding.SingleDeviceSharding(jax.local_devices()[0] if device is None else device)
    return ExportedJit(fn, sharding, sharding, key, name)


def to_device(tree, dtype=None):
    """The leaves of ``tree`` (NumPy, Python or jax values) on the default device, each cast to
    ``dtype`` if given, by one ``jax.device_put`` of host arrays: nothing is compiled. For the
    set-up and the per-call arguments of the sweeps: ``jnp.asarray`` of a host value compiles a
    small program per shape and dtype on jax 0.10 (7-40 ms each on 2 CPU cores, seen 25 times
    in a warm LIP sweep), and on a GPU each is a kernel to build."""
    leaves, treedef = jax.tree_util.tree_flatten(tree)
    host = [np.asarray(x) if dtype is None else np.asarray(x, dtype) for x in leaves]
    return jax.tree_util.tree_unflatten(treedef, jax.device_put(host))


def cached_result(fn, args: tuple, key: str, name: str, host: bool = False):
    """``fn(*args)`` (a pytree of arrays), kept on disk in :func:`export_dir` and read back by
    a later run with the same key: ``key`` (the digest of what ``fn`` closes over), the values
    of ``args``, the dcmjax source, the library versions and the platform. For a small result
    that costs a program's load and run to make (the LIP sweep's push-free walk prefix: about
    0.5 s of a warm sweep's set-up). ``host``: the result read back stays NumPy arrays
    (default: put on the default device). Without a directory, just ``fn(*args)``."""
    directory = export_dir()
    if directory is None:
        return fn(*args)
    path = _file_path(directory, name, ".pkl", key, value_digest(*args))
    if os.path.exists(path):
        try:
            with open(path, "rb") as f:
                tree, leaves = pickle.load(f)
            _touch(path)
            out = jax.tree_util.tree_unflatten(tree, leaves)
            return out if host else to_device(out)
        except Exception:  # noqa: BLE001 (a truncated or foreign file: compute afresh)
            pass
    out = fn(*args)
    leaves, tree = jax.tree_util.tree_flatten(out)
    _write_atomic(path, pickle.dumps((tree, [np.asarray(x) for x in leaves])))
    return out
