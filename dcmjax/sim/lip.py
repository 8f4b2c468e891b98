"""Reduced-order walking simulator: a 3-D linear inverted pendulum (LIP) at 1 kHz.

One robot, written once; batch it with ``jax.vmap``. Each control tick:

1. the DCM is measured exactly, xi = x + b x_dot (CoM at constant height Delta z);
2. the generator tick (plan, push recovery, stumble recovery, eq. (10)) gives the
   commanded VRP;
3. the **real** support polygon caps it: the commanded VRP is projected onto the real
   foot (19 x 9.5 cm) in single support, onto the convex hull of both feet in double
   support. This cap is the ankle strategy's physical limit; the smaller virtual foot
   only decides when to step;
4. the CoM moves exactly (closed form over the tick) under the capped VRP and the push:
   x_ddot = (x - v)/b^2 + F/m;
5. the swing foot follows a minimum-jerk path to the adjusted footstep at no more than
   ``swing_speed`` m/s, plus any swing disturbance; at the end of single support it lands
   where it is, and that landing is the new stance foot. A late retarget or a
   disturbance therefore leaves a touchdown error; the generator's stumble recovery
   (eq. (28)) sees it through the swing-foot tracking error. With step-timing adaptation
   (``params.gen.timing``, a timed generator state) the path's duration is the current
   step's re-timed single support, and the foot lands when that ends.

Fall criterion (documented, also in the README): a rollout falls at the first instant
when (a) the state is non-finite, (b) the CoM is farther than ``leg_reach`` from every
foot on the ground (horizontal distance), or (c) the DCM is farther than ``xi_fall``
from the reference; and at the end of the run it has not recovered if (d) the DCM is
not back within ``xi_tol`` of the reference of the (adjusted) plan. A fallen robot
freezes (its state stops changing, so nothing non-finite propagates).
"""

from __future__ import annotations

import functools
import os
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import hull, polygon, shard
from ..aot import cached_jit, cached_result, to_device, value_digest
from ..dcm import SINGLE, phase_at, plan_dcm
from ..gait import FootShape
from ..generator import GeneratorInputs, GeneratorParams, GeneratorState, init_state, phase_of, tick
from .common import (Push, SwingDisturbance, check_push_setting, evaluate_by_timing, largest_ss_change, tie_carry,
                     support_points, swing_reference)


class LipParams(NamedTuple):
    """Physical and controller parameters, all traced leaves.

    gen: generator parameters (gait, virtual foot, limits, K_xi, strategy switches).
    mass: robot mass [kg] (scales the push).
    real_foot: the real foot polygon that caps the VRP.
    swing_speed: max horizontal swing-foot speed [m/s].
    leg_reach: max horizontal CoM distance from a supporting foot [m].
    xi_fall: DCM error w.r.t. the reference that counts as a fall [m].
    xi_tol: final DCM distance from the reference that counts as recovered [m].
    dt: control and integration step [s].
    """

    gen: GeneratorParams
    mass: float = 76.0
    real_foot: FootShape = FootShape.rectangle(0.19, 0.095)
    swing_speed: float = 3.0
    leg_reach: float = 0.6
    xi_fall: float = 0.5
    xi_tol: float = 0.05
    dt: float = 1e-3


def lip_default_params(stepping: float = 1.0, **gait_kwargs) -> LipParams:
    """The paper's Fig. 5 setting: T_SS/T_DS 0.5/0.1 s, Delta z 0.9 m, virtual foot 10 x 6 cm."""
    from ..gait import Gait

    gen = GeneratorParams(gait=Gait(**gait_kwargs), foot=FootShape.rectangle(0.10, 0.06), stepping=stepping)
    return LipParams(gen=gen)


class LipState(NamedTuple):
    x: jnp.ndarray  # CoM (3,) [m]
    xd: jnp.ndarray  # CoM velocity (3,) [m/s]
    gen: GeneratorState
    feet: jnp.ndarray  # (n+1, 3) where the feet really are (landed positions, yaw)
    swing: jnp.ndarray  # (2,) swing-foot position [m]
    fallen: jnp.ndarray  # bool
    t_fall: jnp.ndarray  # time of the fall [s] (inf if none)


class RolloutResult(NamedTuple):
    """recovered: bool; t_fall [s] (inf when recovered during the run); max_xi_error [m];
    footstep_change: (n+1,) |p_final - p_plan| per footstep [m]; final_xi_error [m];
    trajectory: per-tick record (only when ``record=True``, else None); ss_change: (n+1,)
    change of each step's single-support duration [s] (zeros without timing adaptation)."""

    recovered: jnp.ndarray
    t_fall: jnp.ndarray
    max_xi_error: jnp.ndarray
    footstep_change: jnp.ndarray
    final_xi_error: jnp.ndarray
    trajectory: object
    ss_change: object = None


class Trace(NamedTuple):
    t: jnp.ndarray
    com: jnp.ndarray
    xi: jnp.ndarray
    xi_ref: jnp.ndarray
    vrp_ref: jnp.ndarray
    vrp_cmd: jnp.ndarray
    cop: jnp.ndarray
    swing: jnp.ndarray
    swing_ref: jnp.ndarray
    footsteps: jnp.ndarray
    index: jnp.ndarray
    xi_error: jnp.ndarray
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray
    kind: jnp.ndarray
    step: jnp.ndarray
    swing_error: jnp.ndarray
    local_time: jnp.ndarray
    ss_duration: jnp.ndarray = None


def _lip_step(x, xd, v, force, mass, b, dt):
    """Exact LIP flow over dt with constant VRP v and force: x_ddot = (x - v)/b^2 + F/m."""
    eq = v - b**2 * force / mass  # the (unstable) equilibrium of the CoM
    y = x - eq
    c, s = jnp.cosh(dt / b), jnp.sinh(dt / b)
    return eq + y * c + b * xd * s, (y / b) * s + xd * c


def lip_init(params: LipParams, footsteps, timed: bool = False) -> "LipState":
    """Standing at rest over the midpoint of the first two feet, t = 0. ``timed`` (static):
    a generator state that carries the step durations (for step-timing adaptation)."""
    footsteps = jnp.asarray(footsteps)
    dtype = footsteps.dtype
    x0 = plan_dcm.raw(footsteps, params.gen.gait).vrp_waypoints[0]
    return LipState(x0, jnp.zeros(3, dtype), init_state(footsteps, timing=timed), footsteps, footsteps[0, :2],
                    jnp.asarray(False), jnp.asarray(jnp.inf, dtype))


def timed_state(state: "LipState") -> "LipState":
    """``state`` with a generator state that carries the step durations (none changed yet)."""
    g = state.gen
    if g.ss_change is not None:
        return state
    return state._replace(gen=g._replace(ss_change=to_device(np.zeros(g.footsteps.shape[0], g.footsteps.dtype))))


def _wants_timing(params: LipParams) -> bool:
    """``params.gen.timing`` is concretely > 0 (a traced value needs ``timed=True``)."""
    from .._validate import concrete

    v = concrete(params.gen.timing)
    return v is not None and bool(np.any(v > 0))


def lip_rollout(params: LipParams, footsteps, push: Push, n_ticks: int,
                swing_dist: SwingDisturbance = SwingDisturbance(), record: bool = False,
                state0: "LipState | None" = None, k0=0, t_end=None, timed: bool | None = None):
    """Simulate one robot walking ``footsteps`` (n+1, 3) for ``n_ticks`` ticks of ``params.dt``.

    Starts standing at t = 0, or from ``state0`` at tick ``k0`` (a state returned by an
    earlier call: the sweep simulates the push-free prefix of the walk once and branches
    every push from it). ``n_ticks`` and ``record`` are static; everything else is traced
    (vmap over pushes, parameters, strategies). ``t_end`` [s] (traced; default: the end of
    the run): the outcome is judged then, i.e. falls after it do not count and the final DCM
    error is the one just before it (so runs of several lengths can share one batch).
    ``timed`` (static): run a generator state that carries the step durations, so that
    ``params.gen.timing`` can re-time them; default: on where ``state0`` carries durations
    or ``params.gen.timing`` is concretely > 0 (under ``jit`` with a traced ``timing``, pass
    ``timed=True``). Without it this is the paper's walk exactly.
    Returns ``(RolloutResult, final LipState)``.
    """
    gp = params.gen
    gait = gp.gait
    b = gait.b
    dz = jnp.asarray(gait.com_height)
    footsteps = jnp.asarray(footsteps)
    n = footsteps.shape[0] - 1
    dtype = footsteps.dtype
    if timed is None:
        timed = (state0 is not None and state0.gen.ss_change is not None) or _wants_timing(params)
    st0 = lip_init(params, footsteps, timed) if state0 is None else state0
    if timed:
        st0 = timed_state(st0)
    elif st0.gen.ss_change is not None:
        raise ValueError("state0: carries step durations (a timed state) but timed=False")
    cast = lambda tree: jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), tree)
    push, swing_dist, params = cast(push), cast(swing_dist), cast(params)
    dist_step = phase_at(gait, n, swing_dist.start).step  # the one swing that is disturbed
    t_end = jnp.asarray(jnp.inf if t_end is None else t_end, dtype)

    def body(carry, k):
        st, max_err, _ = carry
        t = (k0 + k) * params.dt
        xi = st.x + b * st.xd
        gen_prev = st.gen
        ph_step, ph_kind, ph_loc = _phase_of(gen_prev, gait, t, n)
        in_ss = ph_kind == SINGLE
        i = jnp.clip(ph_step, 1, n - 1)
        # swing foot: from where that foot is to the adjusted footstep p_{i+1}, over the
        # current step's single support (re-timed, if timing adaptation is on)
        target = gen_prev.footsteps[jnp.clip(i + 1, 0, n), :2]
        start_xy = st.feet[i - 1, :2]
        r_ref = swing_reference(start_xy, target, ph_loc, _t_ss_of(gen_prev, gait, i))
        swing_err = jnp.where(in_ss, st.swing - r_ref, 0.0)
        gen, out = tick(gp, gen_prev, GeneratorInputs(t, xi, swing_err))
        support = hull.point_pairs(support_points(params.real_foot.vertices, st.feet, out.step, out.kind, n))
        cop_xy, _ = hull.project_on_pairs(support, out.vrp_cmd[:2])
        cop = jnp.concatenate([cop_xy, dz[None]])
        force = jnp.concatenate([push.force(t), jnp.zeros(1, dtype)])
        x, xd = _lip_step(st.x, st.xd, cop, force, params.mass, b, params.dt)
        # swing foot motion: track the new reference with a speed limit, plus disturbance
        target_new = gen.footsteps[jnp.clip(i + 1, 0, n), :2]
        r_ref_next = swing_reference(start_xy, target_new, ph_loc + params.dt, _t_ss_of(gen, gait, i))
        disturbed = (ph_step == dist_step) & in_ss
        track = st.swing - jnp.where(disturbed, swing_dist.displacement(t), 0.0)
        move = r_ref_next - track
        dist = jnp.sqrt(jnp.sum(move**2) + 1e-30)
        track = track + move * jnp.minimum(1.0, params.swing_speed * params.dt / dist)
        swing = jnp.where(in_ss, track + jnp.where(disturbed, swing_dist.displacement(t + params.dt), 0.0), st.swing)
        # touchdown: the swing foot lands where it is
        landed = (gen.phase_code != gen_prev.phase_code) & (gen_prev.phase_code % 2 == 0) & (gen_prev.phase_code >= 2)
        land_idx = jnp.clip(gen_prev.phase_code // 2 + 1, 0, n)
        feet = st.feet.at[land_idx, :2].set(jnp.where(landed, st.swing, st.feet[land_idx, :2]))
        # the next swing (single support of step i+1) lifts the current stance foot i
        next_start = feet[jnp.clip(out.step, 1, n - 1), :2]
        swing = jnp.where(landed, next_start, swing)
        # fall detection
        err = polygon.safe_norm((xi - out.xi_ref)[:2])
        com_dist = polygon.safe_norm(hull.project_on_pairs(support, x[:2])[0] - x[:2])
        finite = jnp.all(jnp.isfinite(x)) & jnp.all(jnp.isfinite(xd)) & jnp.all(jnp.isfinite(gen.footsteps))
        falls = (~finite) | (com_dist > params.leg_reach) | (err > params.xi_fall)
        new = LipState(x, xd, gen, feet, swing, st.fallen | falls, jnp.where(falls & ~st.fallen, t, st.t_fall))
        # a fallen robot freezes (and non-finite values never propagate)
        new = jax.tree_util.tree_map(lambda a, o: jnp.where(st.fallen | falls, o, a), new, st)
        new = new._replace(fallen=st.fallen | falls, t_fall=jnp.where(falls & ~st.fallen, t, st.t_fall))
        judged = t < t_end
        max_err = jnp.where(st.fallen | ~judged, max_err, jnp.maximum(max_err, err))
        last_err = jnp.where(judged, jnp.where(new.fallen, jnp.inf, err), carry[2])
        rec = None
        if record:
            rec = Trace(t, st.x, xi, out.xi_ref, out.vrp_ref, out.vrp_cmd, cop, st.swing, r_ref, gen.footsteps,
                        out.index, out.xi_error, out.xi_error_ankle, out.xi_error_step, out.kind, out.step, swing_err, out.local_time,
                        out.ss_duration)
        return (new, max_err, last_err), rec

    zero = jnp.asarray(0.0, dtype)
    carry0 = tie_carry((st0, zero, zero), params, footsteps, push, swing_dist, t_end)
    (st, max_err, final_err), trace = jax.lax.scan(body, carry0, jnp.arange(n_ticks))
    final_err = jnp.where(jnp.isfinite(final_err), final_err, jnp.inf)
    recovered = (~st.fallen | (st.t_fall >= t_end)) & (final_err < params.xi_tol)
    change = polygon.safe_norm(st.gen.footsteps[:, :2] - footsteps[:, :2])
    ss_change = st.gen.ss_change if st.gen.ss_change is not None else jnp.zeros(n + 1, dtype)
    return RolloutResult(recovered, st.t_fall, max_err, change, final_err, trace, ss_change), st


def _phase_of(gen: GeneratorState, gait, t, n):
    ph = phase_of(gait, gen, t)
    return ph.step, ph.kind, ph.local_time


def _t_ss_of(gen: GeneratorState, gait, i):
    """Single-support duration of step i in the generator state (the planned one if the
    state carries no timing)."""
    return gait.t_ss if gen.ss_change is None else gait.t_ss + gen.ss_change[i]


def strategy_params(params: LipParams, strategy) -> LipParams:
    """``params`` for the sweep's strategy column value v (:data:`dcmjax.sweep.STRATEGIES`):
    stepping = min(v, 1), step-timing adaptation on where v > 1.5 (traced; vmap over v)."""
    v = jnp.asarray(strategy)
    gen = params.gen._replace(stepping=jnp.minimum(v, 1.0), timing=jnp.where(v > 1.5, 1.0, 0.0).astype(v.dtype))
    return params._replace(gen=gen)


def pad_size(k: int, chunk: int, smallest: int = 64) -> int:
    """Batch size to pad ``k`` rollouts to: the next power of two from ``smallest`` up,
    capped at ``chunk`` (a handful of compiled shapes serve every call)."""
    size = smallest
    while size < k:
        size *= 2
    return min(size, chunk) if k <= chunk else chunk


class LipSweepBackend:
    """Evaluates batches of push cells on the LIP simulator (for :mod:`dcmjax.sweep`).

    The walk is ``straight_walk(n_steps, step_length, width)`` starting in right stance; the
    push acts ``push_time`` s into the single support of step ``push_step`` (a right
    stance: odd steps), for ``duration`` s; each rollout runs ``settle`` s past the push
    start. The push-free prefix of the walk is simulated once and every cell branches
    from it. Batches are padded to ``chunk`` so one compiled function serves them all.
    Each batch is sharded over ``mesh`` (default: all local devices, see
    :mod:`dcmjax.shard`); pad sizes are rounded up to a multiple of the device count.
    ``split_batches`` (default: on a CPU) cuts each batch into pieces of ``piece`` rollouts
    (default 64; :func:`dcmjax.sim.common.split_pieces`), each padded to ``piece`` (one compiled
    shape), instead of padding it up to a power of two, and runs the pieces side by side from
    threads where the devices leave CPU cores idle (:func:`dcmjax.sim.common.level_piece` sizes
    a piece to one bisection level of a sweep: the CLIs pass that); ``one_shape``
    pads every call to ``chunk`` instead (one compilation serves the whole sweep: the GPU plan).

    The strategy column ``v`` decodes as stepping = min(v, 1) and step-timing adaptation on
    where v > 1.5 (:data:`dcmjax.sweep.STRATEGIES`: 0 ankle, 1 ankle+step, 2
    ankle+step+timing). Cells with timing run in a rollout of their own (a timed generator
    state, see :mod:`dcmjax.timing`); the others run the paper's rollout exactly, so adding
    the timing strategy to a sweep leaves the other strategies' results as they were.
    """

    supports_timing = True  # the ``ankle+step+timing`` strategy (column value 2)

    def __init__(self, params: LipParams | None = None, n_steps: int = 10, step_length: float = 0.15,
                 width: float = 0.2, push_step: int = 3, push_time: float = 0.05, duration: float = 0.1, settle: float = 3.0,
                 chunk: int = 4096, dtype=None, mesh=None, split_batches: bool | None = None,
                 one_shape: bool = False, push_times=None, piece: int | None = None):
        import numpy as np

        from ..dcm import straight_walk

        self.params = params if params is not None else lip_default_params()
        gait = self.params.gen.gait
        dtype = dtype or jnp.result_type(float)  # float32 unless jax_enable_x64
        feet = straight_walk(n_steps, step_length, width)
        # push_times: every push time a later evaluate(..., push_times) may ask for: the
        # push-free prefix runs to the earliest, the rollouts to the latest + settle
        times = [push_time] + ([] if push_times is None else [float(t) for t in push_times])
        for t in times:
            check_push_setting(feet, push_step, t, float(gait.t_ss), duration, settle, float(gait.t_ds))
        dt = float(self.params.dt)
        self.t_ss0 = gait.single_support_start(push_step)
        self.t_push = self.t_ss0 + push_time
        self.k0 = int(round((self.t_ss0 + min(times)) / dt))
        self.n_ticks = int(round((max(times) - min(times) + settle) / dt))
        self.duration, self.settle = duration, float(settle)
        self.feet = to_device(feet, dtype)
        self.chunk = int(chunk)
        self.one_shape = bool(one_shape)  # pad every call to ``chunk``: one compiled shape
        # on a CPU the work, not the call, costs: cut batches into pieces of one shape, pad little
        self.split_batches = jax.default_backend() == "cpu" if split_batches is None else bool(split_batches)
        self.piece = 64 if piece is None else int(piece)
        if self.piece < 1:
            raise ValueError(f"piece: must be a positive number of rollouts, got {piece}")
        self.dtype = dtype
        self.params = to_device(self.params, dtype)
        no_push = to_device(Push(0.0, 0.0, -1.0, float(duration)), dtype)
        prefix = cached_jit(lambda p, feet, push: lip_rollout(p, feet, push, self.k0)[1],
                            value_digest(self.k0), "lip-prefix")
        self.state0 = cached_result(prefix, (self.params, self.feet, no_push), value_digest(self.k0), "lip-prefix-state")

        axes = (None, 0, 0, 0, 0)
        # the timing strategy's rollout: the same prefix (nothing re-timed before the push)
        self.state0_timed = timed_state(self.state0)
        # what _one closes over (baked into its program): the key of its exported programs
        key = value_digest(self.feet, self.state0_timed, (self.k0, self.n_ticks, self.settle, self.duration))
        self._run = shard.shard_batch(jax.vmap(self._one, in_axes=axes), mesh, in_axes=axes, export_key=key,
                                      name="lip")
        self._run_timed = shard.shard_batch(jax.vmap(functools.partial(self._one, timed=True), in_axes=axes), mesh,
                                            in_axes=axes, export_key=key, name="lip-timed")
        self.stance = np.asarray(feet[push_step])
        # pieces side by side from threads where the devices leave cores idle (one device per
        # core, as the CLIs set up, already runs a piece on every core)
        self.workers = max(1, (os.cpu_count() or 1) // self._run.n_devices)

    def _one(self, params, strategy, direction, impulse, t_push, timed=False):
        """One cell: ``strategy`` v -> stepping = min(v, 1), timing on where v > 1.5."""
        p = strategy_params(params, strategy)
        push = Push(direction, impulse, t_push, jnp.asarray(self.duration, self.dtype))
        res, _ = lip_rollout(p, self.feet, push, self.n_ticks, state0=self.state0_timed if timed else self.state0,
                             k0=self.k0, t_end=t_push + self.settle, timed=timed)
        return res._replace(trajectory=None)

    def evaluate(self, stepping, directions, impulses, push_times=None) -> dict:
        """(B,) columns; ``push_times`` [s into the pushed single support] default to
        ``push_time``. Recovered: not fallen within ``settle`` s of the push start (and, as
        for one push time, the DCM error at the end of the run below ``xi_tol``)."""
        t_abs = np.full(len(directions), self.t_push) if push_times is None else self.t_ss0 + np.asarray(push_times)
        columns = [np.asarray(c, float) for c in (stepping, directions, impulses, t_abs)]

        def run_chunk(run, with_timing, st, di, im, tp, k):
            r = run(self.params, *to_device((st, di, im, tp), self.dtype))
            t_fall = np.asarray(r.t_fall)[:k] - tp[:k]
            out = {"recovered": np.asarray(r.recovered)[:k],  # judged at each cell's push + settle
                   "t_fall": np.where(t_fall < self.settle, t_fall, np.inf),
                   "max_xi_error": np.asarray(r.max_xi_error)[:k],
                   "max_footstep_change": np.asarray(r.footstep_change).max(axis=1)[:k]}
            if with_timing:
                out["ss_change"] = largest_ss_change(r.ss_change, k)
            return out

        split = self.piece if self.split_batches and not self.one_shape else 0
        shape = lambda k: self.chunk if self.one_shape else (split if split else pad_size(k, self.chunk))
        size = lambda k: shard.round_up(shape(k), self._run.n_devices)
        workers = self.workers if split else 1
        return evaluate_by_timing(run_chunk, self._run, self._run_timed, columns, self.chunk, size, split, workers)
