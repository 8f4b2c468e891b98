"""Push recovery, eqs. (11)-(26): ankle-correctable DCM error sets and footstep adjustment.

All sets are in the xy-plane, relative to the planned DCM (tilde quantities of the
paper). For every phase the ankle set is written as one Minkowski sum

    Xi_ankle(t) = c_cur(t) R_cur (x) V  (+)  c_next(t) R_next (x) V

with V the virtual foot: in single support (eq. (15)) ``c_next = 0``; in double support
(eq. (20)) both terms are present (a zonotope of up to 8 vertices for rectangles). The
coefficients and f_step are the partial derivatives of the DCM with respect to the VRP
of the current / next foot and to the adjustable footstep. For a step in the middle of a
walk they are exactly eqs. (15), (20), (24) and (26). At the end of the walk the last
VRP waypoint is the midpoint between the final feet and the DCM rests there (see
``dcm.py``); the same derivatives then carry the factors that follow from that
waypoint: d xi_{n,SS,0}/d w_n = 1, and p_{n-1}, p_n reach xi through w_n with weight 1/2.

The stepping strategy is inactive (``index = -1``, ``dp = 0``) in the start phase, in
the last double support and in the stop phase: there is no footstep left to move.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import ankle_fast, polygon
from ._select import select_first
from ._validate import (
    check_finite,
    check_nonnegative,
    check_positive,
    check_shape,
    checked_jit,
    concrete,
    validate_once,
)
from .dcm import (
    DOUBLE,
    SINGLE,
    START,
    DcmPlan,
    Phase,
    dcm_from_phase,
    ds_coefficients,
    gamma_ss,
    phase_at,
    step_constants,
)
from .gait import FootShape, Gait


class AnkleTerms(NamedTuple):
    """Coefficients of the ankle set and of the footstep adjustment at one instant.

    c_cur, c_next: scale of the current / next foot polygon in Xi_ankle (eqs. (15), (20)).
    yaw_cur, yaw_next: yaw [rad] of those feet (R_i, R_{i+1} of eqs. (13), (20)).
    f_step: scalar of eq. (22), d xi(t) / d p_index (eqs. (24), (26)); 1 where inactive.
    index: footstep that the stepping strategy moves, -1 where inactive.
    stance: footstep the kinematic limits refer to (p_i in SS, p_{i+1} in DS).
    """

    c_cur: jnp.ndarray
    c_next: jnp.ndarray
    yaw_cur: jnp.ndarray
    yaw_next: jnp.ndarray
    f_step: jnp.ndarray
    index: jnp.ndarray
    stance: jnp.ndarray


def ankle_terms(footsteps, gait: Gait, ph: Phase) -> AnkleTerms:
    """Ankle-set scales, f_step and the adjustable footstep at phase ``ph``; only the
    footstep yaws (n+1,) and the walk length matter, not the positions."""
    n = footsteps.shape[0] - 1
    yaw = footsteps[:, 2]
    b = gait.b
    c = step_constants(gait)
    i = jnp.clip(ph.step, 1, n - 1)

    def sigma(k):  # d xi_{k,SS,0} / d w_k (through step k); the final rest point: 1
        return jnp.where(k >= n, 1.0, (1.0 - c.g_ss0) + c.g_ss0 * c.a_ds0)

    def footstep_gain(k, d_k, d_n):
        """d xi / d p_k from d xi / d w_k and d xi / d w_n: the final waypoint w_n is the
        midpoint of p_{n-1} and p_n, so p_{n-1} reaches xi through w_n too."""
        return jnp.where(k >= n, 0.5 * d_k, jnp.where(k == n - 1, d_k + 0.5 * d_n, d_k))

    # d xi_{j,DS,0} / d w_n = (gamma_DS,0 gamma_SS,0)^(n-1-j) (1 - alpha_DS,0)
    chain = c.g_ds0 * c.g_ss0

    c_ss_start = (1.0 - c.g_ss0) + c.g_ss0 * c.a_ds0  # eq. (15) at t = 0

    # single support of step i, eqs. (15) and (24)
    g = gamma_ss(jnp.clip(ph.local_time, 0.0, gait.t_ss), gait.t_ss, b)
    c_ss = 1.0 - g + g * c.a_ds0
    d_n_ss = g * chain ** jnp.maximum(n - 1 - i, 0) * (1.0 - c.a_ds0)
    f_ss = footstep_gain(i + 1, g * (c.b_ds0 + c.g_ds0 * sigma(i + 1)), d_n_ss)
    # double support of step i, eqs. (20) and (26)
    a, bb, gd = ds_coefficients(jnp.clip(ph.local_time, 0.0, gait.t_ds), gait.t_ds, b)
    c_ds_next = bb + gd * sigma(i + 1)
    d_n_ds = gd * c.g_ss0 * chain ** jnp.maximum(n - 2 - i, 0) * (1.0 - c.a_ds0)
    f_ds = footstep_gain(i + 2, gd * c.g_ss0 * (c.b_ds0 + c.g_ds0 * sigma(i + 2)), d_n_ds)

    return assemble_terms(ph.kind, i, n, yaw, c_ss_start, c_ss, a, c_ds_next, f_ss, f_ds, g)


def plan_shift_gain(terms: AnkleTerms, n):
    """d xi(t) / d s for a common shift s of the footsteps p_index .. p_n (the adjusted
    footstep with the rest of the plan), scalar. Moving every footstep moves the DCM
    plan by as much (the VRP waypoints are the footsteps plus a constant), so it is 1 minus
    the share of the footsteps before p_index, whose sensitivities are the ankle set's
    scales c_cur (d xi / d p_cur) and c_next (d xi / d p_next, double support); where
    p_index is the last footstep, f_step itself. 1 where inactive, as f_step."""
    return jnp.where((terms.index >= n) | (terms.index < 0), terms.f_step, 1.0 - terms.c_cur - terms.c_next)


def check_replan(name: str, value) -> None:
    """ValueError naming ``name`` unless the (concrete) ``replan`` share lies in [0, 1]."""
    if not isinstance(value, jax.core.Tracer) and not np.all((np.asarray(value) >= 0) & (np.asarray(value) <= 1)):
        raise ValueError(f"{name}: must lie in [0, 1], got {value}")


def replanned_terms(terms: AnkleTerms, n, replan):
    """``terms`` with f_step the DCM's response to moving p_index when the share ``replan``
    (in [0, 1]) of the move also shifts p_index+1 .. p_n: f_step + replan (f_plan - f_step),
    f_plan = :func:`plan_shift_gain`. ``replan = 0`` returns f_step bit for bit. Holds for
    any timing of the walk (the shift argument does not use the durations)."""
    return terms._replace(f_step=terms.f_step + replan * (plan_shift_gain(terms, n) - terms.f_step))


def assemble_terms(kind, i, n, yaw, c_start, c_ss, a_ds, c_ds_next, f_ss, f_ds, like) -> AnkleTerms:
    """The :class:`AnkleTerms` of the phase ``kind`` of step ``i`` (of ``n``) from its
    per-phase pieces: current-foot scale in start / SS / DS, next-foot scale in DS,
    eq. (22)-(26) gains in SS / DS; ``like`` gives the dtype and shape of the ones."""
    is_ss, is_ds = kind == SINGLE, kind == DOUBLE
    ds_active = is_ds & (i + 2 <= n)
    one = jnp.ones_like(like)
    c_cur = select_first([kind == START, is_ss, is_ds], [c_start * one, c_ss, a_ds], one)
    c_next = jnp.where(is_ds, c_ds_next, 0.0 * one)
    i_cur = select_first([kind == START, is_ss | is_ds], [1, i], n)
    yaw_cur, yaw_next = yaw[i_cur], yaw[jnp.minimum(i + 1, n)]
    f_step = select_first([is_ss, ds_active], [f_ss, f_ds], one)
    index = select_first([is_ss, ds_active], [i + 1, i + 2], -1)
    stance = select_first([is_ss, ds_active], [i, i + 1], -1)
    return AnkleTerms(c_cur, c_next, yaw_cur, yaw_next, f_step, index.astype(jnp.int32), stance.astype(jnp.int32))


def ankle_polygon_xy(terms: AnkleTerms, foot: FootShape):
    """:func:`ankle_polygon` as coordinates kept apart, ``(x (2N,), y (2N,))``."""
    vx, vy = foot.vertices[:, 0], foot.vertices[:, 1]
    cx, cy = polygon.rotate_xy(vx, vy, terms.yaw_cur)
    nx, ny = polygon.rotate_xy(vx, vy, terms.yaw_next)
    return polygon.minkowski_sum_xy(terms.c_cur * cx, terms.c_cur * cy, terms.c_next * nx, terms.c_next * ny)


def ankle_polygon(terms: AnkleTerms, foot: FootShape):
    """Xi~_ankle as a polygon (2N, 2), relative to the planned DCM (eqs. (15), (20))."""
    return jnp.stack(ankle_polygon_xy(terms, foot), axis=-1)


def _check_gait_foot(gait, foot):
    if not isinstance(gait, Gait):
        raise ValueError(f"gait: expected a dcmjax.Gait, got {type(gait).__name__}")
    if not isinstance(foot, FootShape):
        raise ValueError(f"foot: expected a dcmjax.FootShape, got {type(foot).__name__}")
    validate_once(Gait.validate, gait)  # once per (immutable) object: a hot loop reuses them
    validate_once(FootShape.validate, foot)


def _check_plan_gait_foot_t(plan, gait, foot, t):
    if not isinstance(plan, DcmPlan):
        raise ValueError(f"plan: expected a DcmPlan from plan_dcm, got {type(plan).__name__}")
    _check_gait_foot(gait, foot)
    check_shape("t", t, ())
    check_finite("t", t)


@checked_jit(_check_plan_gait_foot_t)
def ankle_set(plan: DcmPlan, gait: Gait, foot: FootShape, t):
    """Ankle-correctable DCM error set Xi~_ankle(t) (eqs. (13)-(21)), (2N, 2) xy [m].

    Vertices are relative to the planned DCM xi_plan(t); add ``dcm_at(...).xi[:2]`` for
    the absolute set Xi_ankle of eq. (12).
    """
    n = plan.footsteps.shape[0] - 1
    return ankle_polygon(ankle_terms(plan.footsteps, gait, phase_at(gait, n, t)), foot)


class StepAdjustment(NamedTuple):
    """Result of the stepping strategy at one instant (xy, world frame, metres).

    index: footstep that moves (p_{i+1} in SS, p_{i+2} in DS), -1 if none.
    dp: (2,) footstep adjustment of eq. (22), without kinematic limits.
    f_step: scalar of eq. (22).
    xi_error: (2,) xi~ = xi - xi_plan (eq. (11)).
    xi_error_ankle, xi_error_step: (2,) the split of eq. (11).
    """

    index: jnp.ndarray
    dp: jnp.ndarray
    f_step: jnp.ndarray
    xi_error: jnp.ndarray
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray


def adjustment_from_error(terms: AnkleTerms, foot: FootShape, xi_error):
    """Eqs. (11), (12), (22): project the DCM error onto the ankle set, scale the rest."""
    ax, ay, _ = polygon.project_xy(*ankle_polygon_xy(terms, foot), xi_error[0], xi_error[1])
    return _split_error(terms.index, terms.f_step, xi_error, ax, ay)


def _split_error(index, f_step, xi_error, ax, ay) -> StepAdjustment:
    """Eqs. (11), (22) from the error's projection (ax, ay) onto the ankle set."""
    err_ankle = jnp.stack([ax, ay])
    err_step = xi_error - err_ankle
    dp = jnp.where(index >= 0, err_step / f_step, 0.0)
    return StepAdjustment(index, dp, f_step, xi_error, err_ankle, err_step)


def _check_adjustment(plan, gait, foot, t, xi):
    _check_plan_gait_foot_t(plan, gait, foot, t)
    if np.shape(xi) not in ((2,), (3,)):
        raise ValueError(f"xi: expected shape (2,) or (3,), got {np.shape(xi)}")
    check_finite("xi", xi)


@checked_jit(_check_adjustment)
def step_adjustment(plan: DcmPlan, gait: Gait, foot: FootShape, t, xi) -> StepAdjustment:
    """Footstep adjustment for the measured DCM ``xi`` ((2,) or (3,), world) at time t.

    Moving ``plan.footsteps[index, :2]`` by ``dp`` and re-planning puts the remaining
    DCM error exactly on the boundary of the ankle set (or leaves it inside when
    ``dp = 0``). Kinematic limits are not applied: see :func:`limit_footstep`. In a loop
    with a fixed gait and foot, :func:`make_step_adjustment` checks them once and returns
    a jitted function without per-call checks.
    """
    terms, xi_error = _terms_and_error(plan, gait, t, xi)
    return adjustment_from_error(terms, foot, xi_error)


def _terms_and_error(plan: DcmPlan, gait: Gait, t, xi):
    """The ankle terms at time t and the DCM error xi~ (2,) of eq. (11)."""
    n = plan.footsteps.shape[0] - 1
    ph = phase_at(gait, n, t)
    ref = dcm_from_phase(plan, gait, ph)
    return ankle_terms(plan.footsteps, gait, ph), jnp.asarray(xi)[:2] - ref.xi[:2]


def _fast_adjustment(plan: DcmPlan, gait: Gait, tables: ankle_fast.SumTables, t, xi) -> StepAdjustment:
    """:func:`step_adjustment` for the constant foot of ``tables`` (see :mod:`dcmjax.ankle_fast`).

    The ankle terms and the DCM error are handed on as one vector (an optimisation barrier):
    XLA:CPU would otherwise recompute them in each consumer of the projection and make a
    kernel of each shared expensive one (issue 13: 22 kernels and 1.8 us more without it).
    """
    terms, err = _terms_and_error(plan, gait, t, xi)
    dt = err.dtype
    packed = jax.lax.optimization_barrier(jnp.stack([
        err[0], err[1], terms.c_cur, terms.c_next, terms.yaw_cur, terms.yaw_next, terms.f_step,
        terms.index.astype(dt)]).astype(dt))
    err, f_step, index = packed[:2], packed[6], packed[7].astype(jnp.int32)
    ax, ay, _ = ankle_fast.project_on_sum(tables, *packed[2:6], err[0], err[1])
    return _split_error(index, f_step, err, ax, ay)


def make_step_adjustment(gait: Gait, foot: FootShape, fields: tuple | None = None):
    """A jitted :func:`step_adjustment` for a fixed gait and virtual foot:
    ``(plan, t, xi) -> StepAdjustment`` (or the tuple of the chosen ``fields``).

    ``gait`` and ``foot`` are checked once here and baked into the compiled function as
    constants (change them by calling ``make_step_adjustment`` again), so XLA folds every
    quantity that depends on them alone; ``plan``, ``t`` and ``xi`` are traced, and new
    values of the same shapes reuse the compiled function. Nothing is checked per call
    (:func:`step_adjustment` is the checked call). ``fields`` picks the outputs, e.g.
    ``("index", "dp")`` for a controller: on the CPU each array crossing the jit boundary
    costs about a microsecond. Batch with ``jax.vmap(fn, in_axes=(None, 0, 0))``; for
    sweeps over the gait or the foot use ``step_adjustment.raw`` (they stay traced there).

    With a concrete foot the ankle set is not merged edge by edge as in
    :func:`step_adjustment`: its merge order is tabulated once here over the feet's relative
    yaw and the projection walks all edges in one pass (:mod:`dcmjax.ankle_fast`). No
    reduction op is left (XLA:CPU runs one at several times a small kernel's cost): for a
    rectangular foot and ``("index", "dp")`` it compiles to 16 small kernels (the general
    solve: about 50 with 6 reductions). A traced foot takes the general merge.

    The results equal ``step_adjustment(plan, gait, foot, t, xi)`` to rounding (XLA may
    fold the constant part with other roundings than its compiled kernels).
    """
    _check_gait_foot(gait, foot)
    if fields is not None:
        fields = tuple(fields)
        bad = [f for f in fields if f not in StepAdjustment._fields]
        if bad:
            raise ValueError(f"fields: unknown output(s) {bad}; choose from {StepAdjustment._fields}")
    # NumPy leaves are copied (a later change to the caller's array must not leak into a
    # retrace); Python scalars stay weakly typed, as in step_adjustment.raw
    gait, foot = jax.tree_util.tree_map(lambda x: jnp.asarray(x) if isinstance(x, np.ndarray) else x, (gait, foot))

    vertices = concrete(foot.vertices)
    tables = None if vertices is None else ankle_fast.sum_tables(vertices)

    def run(plan, t, xi):
        if tables is None:  # a traced foot: the general merge
            adj = step_adjustment.raw(plan, gait, foot, t, xi)
        else:
            adj = _fast_adjustment(plan, gait, tables, t, xi)
        return adj if fields is None else tuple(getattr(adj, f) for f in fields)

    return jax.jit(run)


class StepLimits(NamedTuple):
    """Kinematic limits on an adjusted footstep, in the stance foot's frame [m].

    max_dx: |x| of the footstep relative to the stance foot (paper: 0.20).
    max_dy: lateral step size: |y| may differ from ``nominal_width`` by at most this
        (paper: 0.15).
    min_width: the feet stay at least this far apart laterally (paper: 0.18).
    nominal_width: the lateral foot distance of the planned walk (0.20 here).
    """

    max_dx: float = 0.20
    max_dy: float = 0.15
    min_width: float = 0.18
    nominal_width: float = 0.20

    def validate(self) -> "StepLimits":
        for name in ("max_dx", "max_dy", "min_width", "nominal_width"):
            check_shape(f"limits.{name}", getattr(self, name), ())
        check_positive("limits.max_dx", self.max_dx)
        check_nonnegative("limits.max_dy", self.max_dy)
        check_nonnegative("limits.min_width", self.min_width)
        check_positive("limits.nominal_width", self.nominal_width)
        return self


def lateral_range(limits: StepLimits):
    """``(lo, hi)`` [m]: the lateral distance an adjusted footstep keeps from the stance
    foot, at least ``min_width`` (and ``nominal_width - max_dy``), at most ``nominal_width + max_dy``."""
    lo = jnp.maximum(limits.min_width, limits.nominal_width - limits.max_dy)
    return lo, jnp.maximum(limits.nominal_width + limits.max_dy, lo)


def limit_footstep(footstep_xy, stance, limits: StepLimits, side_reference_xy=None):
    """Clip an adjusted footstep (2,) to the kinematic limits around ``stance`` (3,).

    The swing foot's side (left/right of the stance foot) is the sign of the lateral
    offset of ``side_reference_xy`` (the footstep before the adjustment; defaults to
    ``footstep_xy``) in the stance frame: an adjustment never makes the legs cross. The
    foot stays on that side, at least ``min_width`` and at most ``nominal_width +
    max_dy`` away laterally, and within ``max_dx`` forward and backward.
    """
    rot = polygon.rotation(stance[2])
    rel = rot.T @ (footstep_xy - stance[:2])
    ref = footstep_xy if side_reference_xy is None else side_reference_xy
    side = jnp.where((rot.T @ (ref - stance[:2]))[1] >= 0, 1.0, -1.0)
    lat_lo, lat_hi = lateral_range(limits)
    x = jnp.clip(rel[0], -limits.max_dx, limits.max_dx)
    y = side * jnp.clip(side * rel[1], lat_lo, lat_hi)
    return stance[:2] + rot @ jnp.stack([x, y])
