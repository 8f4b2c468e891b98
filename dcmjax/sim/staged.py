"""A batched walking rollout run as several programs compiled side by side.

Why: a cold MJX sweep on a GPU spends most of its time in XLA compiling the one rollout
program (about 17 s on a fast host, 25-35 s on slow ones, for toro), and XLA compiles one
program on about 3.4 of the host's cores. Separate programs compile in parallel: on one H200
(2026-12-24, ``docs/gpu/h200_2026-12-24_staged/``) ``mjx.step`` of toro, batch 432, compiled
in 10.6 s as one program and in 6.0 s as the five pieces of :func:`physics_stages` side by
side; two copies of the whole step in two threads took 9.4 s, not 21. So
:class:`StagedBatch` cuts every tick into a few programs (the controller before the step,
``mjx.step`` in pieces, the bookkeeping after it: :class:`WalkProgram` in
:mod:`dcmjax.sim.mjx_walk_tsc`), traces them one after another, compiles them in threads,
and runs the ticks from a Python loop. The stages pass the whole state as one flat array per
dtype (:class:`Packer`): passed as its 150 leaves, a tick took 19 ms instead of 3 ms.

Where to cut was measured per tick (warm, batch 432, 1375 ticks, one H200): the scan 0.89 ms;
seven programs (controller | kinematics | rest of position | velocity | solver | integrator |
bookkeeping) 2.99 ms; four (controller | kinematics | rest of position + velocity | solver +
integrator + bookkeeping) **1.13 ms**, the first call 13.4 s against the scan's 23.6 s; three
with a cut between the position and velocity stages 2.36 ms. The default is the four. A cold
Fig. 5 sweep of toro (24 x 2) on one H200 took 27.0 / 29.8 s as a process against the scan's
40.7 s on the same machine (XLA's compilation 12.8 / 14.0 s against 27.0 s; the rollouts 3.4
against 2.9 s a call). The ops are those of the scan; only the cut into programs differs, so
values differ in the last float bits (XLA fuses each program on its own): 5 of 48 cells of
that sweep read differently from the scan's, as two runs of one program do (3-5). On a CPU the
scan stays the default: XLA:CPU already compiles one program on both cores, and there a
staged tick costs 3-5x the scan's (batch 4).

Because the ticks run from Python, a call may start at any tick: given a ``prefix`` rule (the
walking backend's: cells of one strategy walk alike until the earliest push), the first call
keeps the state at the push and later calls with the same parameter values start there, as
the LIP backend's cells branch from one push-free prefix (a Fig. 5 rollout is 1125 of its 2625
ticks before the push).
"""

from __future__ import annotations

import functools
import hashlib
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, NamedTuple

import threading

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import NamedSharding, PartitionSpec as P

from ..aot import ExportedJit
from ..shard import AXIS, pad_rows, round_up

PLANS = ("scan", "staged")
# a key's rows agree (:meth:`Packer.rows_agree`) within this share of each state leaf's largest
# magnitude. Rows of equal inputs differ with the batch around them (XLA's vectorised loops; on a
# GPU its atomics), which 1124 ticks of walking grow: up to 2.1e-4 of a leaf's scale on this CPU
# (batch 16), 1.7e-3 / 2.6e-3 on one H200 (batch 432, the two strategies; qacc, the solver's
# output; qvel 4.4e-4 / 9.4e-4; docs/gpu/h200_2026-12-24_e/). A 0.5 N s push begun early would
# move toro's root by 0.007 m/s, 1.6e-2 of qvel's scale; a real push, more
PREFIX_RTOL = 1e-2
PREFIX_CHECK_ROWS = 64  # rows of a key checked, spread over it (the first among them)
PREFIX_PARAM_SETS = 8  # parameter sets whose kept prefixes are held (the least recently used dropped)
# programs a tick, as counts of consecutive stages of [controller, 5 physics pieces, bookkeeping]:
# controller | kinematics | rest of position + velocity | solver + integrator + bookkeeping
DEFAULT_GROUPS = (1, 1, 2, 3)
# the order DEFAULT_GROUPS' tick programs are traced in: the longest to compile first, so its
# compilation starts earliest (tracing is serial, about 1.2-2 s a program on a GPU host). Measured
# on one H100 (2026-12-24, docs/gpu/h100_2026-12-24_b/): compilations of 6.9 / 5.8 / 4.9 / 2.8 s
# for programs 2 / 1 / 0 / 3 (the G1's are as large in the same order: 8692 / 7865 / 6153 / 4726
# StableHLO operations); traced in program order the last compilation ended 2 s later
DEFAULT_TRACE_ORDER = (2, 1, 0, 3)


def default_plan() -> str:
    """``"staged"`` on a GPU (compilation dominates a cold sweep), ``"scan"`` elsewhere."""
    return "staged" if jax.default_backend() == "gpu" else "scan"


def check_plan(plan: str | None) -> str:
    """``plan`` (None: :func:`default_plan`), or ValueError naming the field."""
    if plan is None:
        return default_plan()
    if plan not in PLANS:
        raise ValueError(f"rollout_plan: must be one of {', '.join(PLANS)}, got {plan!r}")
    return plan


def physics_stages(mx) -> list:
    """``mjx.step(mx, d)`` as functions ``d -> d`` whose composition is ``mjx.step``: the
    kinematics, the rest of the position stage (``mjx.fwd_position`` after the kinematics,
    then ``sensor_pos``), the velocity stage with actuation and the smooth acceleration, the
    constraint solver (``sensor_acc``), the integrator; the order is ``mjx.forward``'s (tested
    against ``mjx.step``). Models the cut does not cover (another integrator, MuJoCo Warp)
    get ``[mjx.step]`` whole."""
    from mujoco import mjx

    integrators = {mjx.IntegratorType.EULER: mjx.euler, mjx.IntegratorType.IMPLICITFAST: mjx.implicit}
    if getattr(mx, "impl", mjx.Impl.JAX) != mjx.Impl.JAX or mx.opt.integrator not in integrators:
        return [lambda d: mjx.step(mx, d)]
    position = (mjx.com_pos, mjx.camlight, mjx.tendon, mjx.crb, mjx.tendon_armature, mjx.factor_m, mjx.collision,
                mjx.make_constraint, mjx.transmission, mjx.sensor_pos)
    velocity = (mjx.fwd_velocity, mjx.sensor_vel, mjx.fwd_actuation, mjx.fwd_acceleration)

    def chain(fns):
        def run(d):
            for f in fns:
                d = f(mx, d)
            return d
        return run

    def solve(d):
        if d._impl.efc_J.size == 0:  # as mjx.forward: no constraint rows, the smooth acceleration
            return d.replace(qacc=d.qacc_smooth)
        return mjx.sensor_acc(mx, mjx.solve(mx, d))

    return [lambda d: mjx.kinematics(mx, d), chain(position), chain(velocity), solve,
            lambda d: integrators[mx.opt.integrator](mx, d)]


class Packer:
    """The layout of one pytree (its leaves' shapes and dtypes, e.g. from ``jax.eval_shape``)
    as one flat array per dtype: ``pack(tree) -> {dtype name: (n,) array}``, ``unpack``
    back. For one rollout; ``jax.vmap`` makes them (B, n)."""

    def __init__(self, example):
        leaves, self.tree = jax.tree_util.tree_flatten(example)
        self.slots, sizes = [], {}
        for x in leaves:
            name, size = jnp.dtype(x.dtype).name, int(np.prod(x.shape, dtype=int))
            self.slots.append((name, sizes.get(name, 0), tuple(x.shape)))
            sizes[name] = sizes.get(name, 0) + size
        self.sizes = sizes

    def pack(self, tree, xp=jnp) -> dict:
        """``xp``: ``jnp`` inside a program, ``np`` for host values (nothing compiled)."""
        leaves, tree_def = jax.tree_util.tree_flatten(tree)
        if tree_def != self.tree:
            raise ValueError(f"pack: the tree {tree_def} is not the layout's {self.tree}")
        parts: dict = {name: [] for name in self.sizes}
        for (name, _, shape), x in zip(self.slots, leaves):
            x = xp.asarray(x)
            if x.shape != shape or x.dtype.name != name:
                raise ValueError(f"pack: a leaf of shape {x.shape} {x.dtype} where the layout has {shape} {name}")
            parts[name].append(x.reshape(-1))
        return {name: xp.concatenate(p) if p else xp.zeros(0, name) for name, p in parts.items()}

    def rows_agree(self, rows: dict, rtol: float) -> bool:
        """Whether host rows ``{dtype name: (B, n)}`` of this layout agree with their first:
        each floating leaf within ``rtol`` x its largest finite magnitude in the first row
        (non-finite entries equal), every other leaf equal."""
        for name, off, shape in self.slots:
            a = rows[name][:, off:off + int(np.prod(shape, dtype=int))]
            if not np.issubdtype(a.dtype, np.floating):
                if not np.array_equal(a, np.broadcast_to(a[:1], a.shape)):
                    return False
                continue
            finite = np.isfinite(a[:1])
            if not (np.array_equal(np.isfinite(a), np.broadcast_to(finite, a.shape))
                    and np.array_equal(np.where(finite, 0, a), np.broadcast_to(np.where(finite, 0, a[:1]), a.shape),
                                       equal_nan=True)):
                return False
            with np.errstate(invalid="ignore"):  # inf - inf where both rows are inf: masked
                d = np.where(finite, a - a[:1], 0.0)
            scale = np.max(np.abs(np.where(finite, a[:1], 0.0)), initial=0.0)
            if np.max(np.abs(d), initial=0.0) > rtol * scale:
                return False
        return True

    def unpack(self, flat: dict):
        leaves = [flat[name][off:off + int(np.prod(shape, dtype=int))].reshape(shape) for name, off, shape in self.slots]
        return jax.tree_util.tree_unflatten(self.tree, leaves)


class _Programs(NamedTuple):
    init: Callable
    tick: list
    finish: Callable
    state: "Packer"  # the stage state's layout


class StagedBatch:
    """Drop-in for :func:`dcmjax.shard.shard_batch` of a vmapped walking rollout:
    ``self(params, *cells)`` -> the batched :class:`TscResult`; ``program(params, *cell) ->
    WalkProgram`` builds one robot's walk (``cell``: scalars); ``physics``: the functions of
    :func:`physics_stages`; ``n_ticks`` physics steps. Cells are sharded over ``mesh`` as
    :class:`dcmjax.shard.ShardedBatch` shards them; each stage is an
    :class:`dcmjax.aot.ExportedJit` (``export_key``, ``name`` + the stage's index), so a warm
    run reads every stage from disk. Each batch size and parameter layout compiles once (under a
    lock).
    ``groups``: how many consecutive stages of [controller, *physics, bookkeeping] each
    program runs (default: the measured four programs, module docstring; one per stage for
    other physics cuts); ``pack``: pass the state as one array per dtype (False: as its
    leaves, for the measurement only). ``traced``: an event set once the first programs are
    traced (or their build failed), from when the build needs no more of Python's time than
    waiting: a caller's host work (a sweep's bounds) can wait for it rather than slow the
    serial tracing down (the GIL). ``prefix(cols) -> (k0, keys)`` (``cols``: the call's
    (k, n) cells): rows of equal ``key`` run the same first ``k0`` ticks whatever the rest of
    their cell (a push not begun yet). A call that starts from tick 0 keeps one row per key at
    tick ``k0`` (where the key's rows agree: checked where it has several); a later call with
    the same parameter values whose every key has a kept row at a tick <= its own ``k0``
    starts from there (the latest such tick): the push sweeps' second and later calls skip the
    walk up to the push (about 40 % of a Fig. 5 rollout)."""

    def __init__(self, program: Callable, physics: list, n_ticks: int, mesh, export_key: str | None, name: str,
                 groups=None, pack: bool = True, traced: threading.Event | None = None, prefix: Callable | None = None):
        self.program, self.n_ticks, self.mesh = program, int(n_ticks), mesh
        self.n_devices = int(mesh.devices.size)
        self.batched, self.replicated = NamedSharding(mesh, P(AXIS)), NamedSharding(mesh, P())
        self._physics = list(physics)
        n_fns = len(self._physics) + 2
        if groups is None:  # measured per tick (module docstring): a cut between mjx's position and
            # velocity stages made a tick 2.6x slower on the GPU (reason not found), the others little
            groups = DEFAULT_GROUPS if n_fns == sum(DEFAULT_GROUPS) else (1,) * n_fns
        self.groups = tuple(groups)
        if sum(self.groups) != n_fns or min(self.groups) < 1:
            raise ValueError(f"groups: positive counts of consecutive stages summing to {n_fns}, got {self.groups}")
        self.pack = bool(pack)
        self.traced = threading.Event() if traced is None else traced
        self.prefix, self._snapshots = (prefix if self.pack else None), {}
        self.prefix_ticks_skipped = self.prefix_disagreed = 0  # what the snapshots saved, and refused
        self._key, self._name = export_key, name
        self._compiled: dict = {}
        self._lock, self._prefix_lock = threading.Lock(), threading.Lock()

    def _layouts(self, params, cells):
        """Packers of the parameters and of one rollout's stage state (k, carry, d, aux), and
        that state's shapes."""
        cell = jax.ShapeDtypeStruct(cells.shape[1:], cells.dtype)

        def state0(p, c):
            prog = self.program(p, *c)
            carry1, d_in, aux, _ = prog.pre(prog.carry0, jnp.int32(0))
            return jnp.int32(0), prog.carry0, d_in, aux

        shape = jax.eval_shape(state0, params, cell)
        return Packer(params), Packer(shape), shape

    def _build(self, params, cells):
        """Every stage's program for this batch, traced one after another here and compiled
        side by side in threads."""
        pk, sk, shape = self._layouts(params, cells)

        def stage(fn, out_state=True):
            def one(flat_params, cell, flat_state):
                # the walk is built (traced) only in programs that use it, not in the physics' own
                prog = functools.cache(lambda: self.program(pk.unpack(flat_params),
                                                            *[cell[i] for i in range(cell.shape[0])]))
                state = flat_state if flat_state is None or not self.pack else sk.unpack(flat_state)
                out = fn(prog, state)
                return sk.pack(out) if out_state and self.pack else out
            return one

        def init(prog, _):
            carry0 = prog().carry0
            zeros = jax.tree_util.tree_map(lambda s: jnp.zeros(s.shape, s.dtype), shape[3])
            return jnp.int32(0), carry0, carry0[0], zeros

        def pre(prog, s):
            k, carry, _, _ = s
            carry1, d_in, aux, _ = prog().pre(carry, k)
            return k, carry1, d_in, aux

        def physics(f):
            return lambda prog, s: (s[0], s[1], f(s[2]), s[3])

        def post(prog, s):
            k, carry1, d_next, aux = s
            return k + 1, prog().post(carry1, d_next, aux), d_next, aux

        fns = [pre] + [physics(f) for f in self._physics] + [post]
        cuts = np.cumsum((0,) + self.groups)
        fns = [functools.reduce(lambda f, g: lambda prog, s: g(prog, f(prog, s)), fns[a:b])
               for a, b in zip(cuts[:-1], cuts[1:])]
        flat_params = jax.device_put(pk.pack(params, np), self.replicated)
        init_one = stage(init)
        init_batch = jax.vmap(lambda p, c: init_one(p, c, None), in_axes=(None, 0))
        state = jax.eval_shape(init_batch, flat_params, cells)
        shard = (self.replicated, self.batched, self.batched)
        jits = [(ExportedJit(init_batch, shard[:2], self.batched, self._key, f"{self._name}-init"),
                 (flat_params, cells))]
        jits += [(ExportedJit(jax.vmap(stage(f), in_axes=(None, 0, 0)), shard, self.batched, self._key,
                                    f"{self._name}-{i}"), (flat_params, cells, state)) for i, f in enumerate(fns)]
        jits.append((ExportedJit(jax.vmap(stage(lambda prog, s: prog().finish(s[1]), False), in_axes=(None, 0, 0)),
                                       shard, self.batched, self._key, f"{self._name}-finish"),
                     (flat_params, cells, state)))
        # init first (the others' state comes from it, and it is small), the tick's programs
        # longest-compiling first, finish last
        ticks = list(DEFAULT_TRACE_ORDER) if self.groups == DEFAULT_GROUPS else list(range(len(fns)))
        order = [0] + [1 + i for i in ticks] + [len(jits) - 1]
        futures = {}
        with ThreadPoolExecutor(len(jits)) as pool:
            try:
                for i in order:
                    j, args = jits[i]
                    futures[i] = pool.submit(j.lower(*args).compile)
            finally:
                self.traced.set()
            compiled = [futures[i].result() for i in range(len(jits))]
        return _Programs(compiled[0], compiled[1:-1], compiled[-1], sk), pk

    def _start(self, progs, flat_params, flat_host, cols, cells_d):
        """``(state, first tick, capture)``: the state to run from, at tick 0 (``init``) or at a
        kept snapshot of the shared push-free prefix; ``capture``: ``(k0, keys, store, layout)``
        to keep this call's state at tick ``k0``, or None."""
        if self.prefix is None:
            return progs.init(flat_params, cells_d), 0, None
        k0, keys = self.prefix(cols)
        k0 = min(int(k0), self.n_ticks)
        if k0 < 1:
            return progs.init(flat_params, cells_d), 0, None
        digest = lambda a: hashlib.sha256(np.ascontiguousarray(a).tobytes()).hexdigest()
        pkey = (tuple(progs.state.slots), tuple((n, a.shape, digest(a)) for n, a in sorted(flat_host.items())))
        with self._prefix_lock:  # the latest PREFIX_PARAM_SETS parameter sets (a tuner makes one a step)
            store = self._snapshots.pop(pkey, {})
            self._snapshots[pkey] = store
            while len(self._snapshots) > PREFIX_PARAM_SETS:
                self._snapshots.pop(next(iter(self._snapshots)))  # dicts keep insertion order
        kept = [set(store.get(g, {})) for g in set(keys)]
        usable = [t for t in set.intersection(*kept) if t <= k0] if kept else []
        if not usable:
            return progs.init(flat_params, cells_d), 0, (k0, keys, store, progs.state)
        t0 = max(usable)
        rows = {name: np.stack([store[g][t0][name] for g in keys]) for name in store[keys[0]][t0]}
        self.prefix_ticks_skipped += t0
        return jax.device_put(rows, self.batched), t0, (k0, keys, store, progs.state) if t0 < k0 else None

    def _capture(self, state, k0, keys, store, layout):
        """Keep one row per key of ``state`` (at tick ``k0``) where the key's rows agree
        (:meth:`Packer.rows_agree`, :data:`PREFIX_RTOL`): their push-free prefix did not depend
        on the rest of the cell (a key of one row has nothing to be checked against)."""
        host = jax.device_get(state)
        keys = np.asarray(keys)
        for g in set(keys.tolist()):
            idx = np.flatnonzero(keys == g)
            row = {name: a[idx[0]] for name, a in host.items()}
            # a spread of the key's rows is evidence enough, and checking all 8192 of a phase map's
            # batch took 0.55 s (this CPU) with the device idle
            sample = idx[np.unique(np.linspace(0, len(idx) - 1, min(len(idx), PREFIX_CHECK_ROWS)).astype(int))]
            if layout.rows_agree({name: a[sample] for name, a in host.items()}, PREFIX_RTOL):
                store.setdefault(g, {})[k0] = {name: np.array(r) for name, r in row.items()}
            else:
                self.prefix_disagreed += 1

    def __call__(self, params, *cells):
        cols = np.stack([np.asarray(c) for c in cells], axis=1)
        k = len(cols)
        size = round_up(max(k, 1), self.n_devices)
        cols = pad_rows(cols, size)
        cells_d = jax.device_put(cols, self.batched)
        # a parameter set of another layout (an optional leaf set, a tuner's) needs programs of its own
        leaves, tree = jax.tree_util.tree_flatten(params)
        sig = (size, cols.dtype.name, tree, tuple((np.shape(x), jnp.result_type(x).name) for x in leaves))
        with self._lock:
            if sig not in self._compiled:
                self._compiled[sig] = self._build(params, cells_d)
        progs, pk = self._compiled[sig]
        flat_host = pk.pack(params, np)
        flat_params = jax.device_put(flat_host, self.replicated)
        state, first, capture = self._start(progs, flat_params, flat_host, cols, cells_d)
        # XLA:CPU runs every device's part of a program on one small thread pool: two programs
        # in flight whose parts meet in an all-reduce (the solver's loop over a sharded batch)
        # can each hold a thread the other needs, and wait for ever (seen on 2 cores, 2 devices)
        wait = self.n_devices > 1 and self.mesh.devices.flat[0].platform == "cpu"
        for tick in range(first, self.n_ticks):
            if capture is not None and tick == capture[0]:
                self._capture(state, *capture)
            for run in progs.tick:
                state = run(flat_params, cells_d, state)
                if wait:
                    jax.block_until_ready(state)
        out = progs.finish(flat_params, cells_d, state)
        return out if size == k else jax.tree_util.tree_map(lambda a: a[:k], out)
