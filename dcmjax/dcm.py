"""DCM reference generation, eqs. (1)-(9) of Mesesan, Engelsberger and Ott (ICRA 2021).

Footsteps and phases
--------------------
``footsteps`` has shape (n+1, 3): rows ``(x, y, yaw)`` of foot centres in the world
frame, n >= 2. The robot starts standing on ``p_0`` and ``p_1``; ``p_1`` is the first
stance foot and the foot on ``p_0`` swings to ``p_2``, and so on: step i (i = 1 .. n-1)
is a single support on ``p_i`` (swinging to ``p_{i+1}``) followed by a double support
from ``p_i`` to ``p_{i+1}``. The walk ends standing on ``p_{n-1}`` and ``p_n``.

VRP waypoints ``w_k`` (eq. (2), at height Delta z):

* ``w_0`` = midpoint of ``p_0`` and ``p_1`` (standing),
* ``w_k`` = ``p_k`` for k = 1 .. n-1,
* ``w_n`` = midpoint of ``p_{n-1}`` and ``p_n`` (standing at the end).

Phases added to the paper's SS/DS steps (documented in the README):

* start, duration ``gait.t_start``: the DCM leaves rest at ``w_0`` on a cubic Hermite
  curve and arrives at ``xi_{1,SS,0}`` with the velocity of the first single support;
  the VRP is *defined* as ``xi - b xi_dot`` so eq. (1) holds exactly and the VRP is
  continuous (it starts at ``w_0`` and ends at ``w_1``).
* the last double support (step n-1) moves the VRP from ``w_{n-1}`` to ``w_n`` with the
  boundary condition ``xi(T_DS) = w_n``: the DCM then rests over ``w_n`` forever (stop).

Exponential coefficients use ``exp((t - T)/b)`` (in (0, 1] on a phase): DESIGN.md notes
that the minus sign in the seed text of the paper is a transcription error.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._select import select_first
from ._validate import check_finite, check_shape, checked_jit, validate_once
from .gait import Gait

# Phase kinds.
START, SINGLE, DOUBLE, STOP = 0, 1, 2, 3


class DcmPlan(NamedTuple):
    """Result of the backward recursion (all in the world frame, metres).

    footsteps: (n+1, 3) the footsteps the plan was made from.
    vrp_waypoints: (n+1, 3) ``w_k`` (see module docstring), z = Delta z.
    xi_ss0: (n+1, 3) DCM at the start of the single support of step k, eq. (5);
        row 0 is the DCM at rest at the start, row n the final rest point ``w_n``.
    xi_ds0: (n+1, 3) DCM at the start of the double support of step k, eq. (9);
        row 0 unused (= ``w_0``), row n = ``w_n``.
    """

    footsteps: jnp.ndarray
    vrp_waypoints: jnp.ndarray
    xi_ss0: jnp.ndarray
    xi_ds0: jnp.ndarray


class DcmState(NamedTuple):
    """DCM reference at one instant.

    xi, xi_dot, vrp: (3,) DCM [m], DCM velocity [m/s], VRP [m] (world frame).
    step: int, index of the current step (0 = start, 1..n-1 = walking, n = stop).
    double_support: bool, True in double support (and in the start and stop phases).
    local_time: time since the start of the current phase [s].
    kind: int, one of START, SINGLE, DOUBLE, STOP.
    """

    xi: jnp.ndarray
    xi_dot: jnp.ndarray
    vrp: jnp.ndarray
    step: jnp.ndarray
    double_support: jnp.ndarray
    local_time: jnp.ndarray
    kind: jnp.ndarray


class Phase(NamedTuple):
    step: jnp.ndarray
    kind: jnp.ndarray
    local_time: jnp.ndarray


# --- coefficients ---------------------------------------------------------------------


def gamma_ss(t, t_ss, b):
    """gamma_SS(t) = exp((t - T_SS)/b), eq. (4)."""
    return jnp.exp((t - t_ss) / b)


def ds_coefficients(t, t_ds, b):
    """(alpha_DS, beta_DS, gamma_DS)(t) of eq. (7); convex by eq. (8).

    Written with x = (T_DS - t)/b and expm1 so that they stay nonnegative and sum to 1
    to rounding even when T_DS << b.
    """
    x = (t_ds - t) / b
    one_minus_g = -jnp.expm1(-x)  # 1 - gamma_DS
    alpha = jnp.maximum((b / t_ds) * (x - one_minus_g), 0.0)
    beta = jnp.maximum(one_minus_g - alpha, 0.0)
    gamma = jnp.exp(-x)
    return alpha, beta, gamma


class StepConstants(NamedTuple):
    """Phase-start coefficients used in eqs. (5), (9), (14)-(26)."""

    g_ss0: jnp.ndarray  # gamma_SS,0
    a_ds0: jnp.ndarray  # alpha_DS,0
    b_ds0: jnp.ndarray  # beta_DS,0
    g_ds0: jnp.ndarray  # gamma_DS,0


def step_constants(gait: Gait) -> StepConstants:
    b = gait.b
    a0, b0, g0 = ds_coefficients(0.0, gait.t_ds, b)
    return StepConstants(gamma_ss(0.0, gait.t_ss, b), a0, b0, g0)


# --- plan ------------------------------------------------------------------------------


def vrp_waypoints(footsteps, gait: Gait):
    """VRP waypoints w_k (n+1, 3) of eq. (2) plus the standing midpoints."""
    p = footsteps[:, :2]
    w_xy = p.at[0].set(0.5 * (p[0] + p[1])).at[-1].set(0.5 * (p[-2] + p[-1]))
    dz = jnp.broadcast_to(jnp.asarray(gait.com_height, p.dtype), (p.shape[0], 1))
    return jnp.concatenate([w_xy, dz], axis=1)


def xi_ds0_rows(w, c: StepConstants, rows):
    """xi_{k,DS,0} (eq. (9)) for the steps ``rows`` (R,), (R, 3), from the waypoints w.

    The backward recursion of eqs. (5) and (9) unrolled: with rho = gamma_DS,0 gamma_SS,0,
        xi_{k,DS,0} = alpha_DS,0 w_k + (1 - alpha_DS,0 - rho) w_{k+1} + rho xi_{k+1,DS,0}
    and xi_{n,DS,0} = w_n (the walk ends at rest), so
        xi_{k,DS,0} = sum_{j >= k} rho^(j-k) term_j,
    with term_j the bracket above (term_n = w_n). Valid for 1 <= k <= n. A weighted sum
    per row: no sequential loop, and only the rows a caller needs.
    """
    n = w.shape[0] - 1
    rho = c.g_ds0 * c.g_ss0
    lag = jnp.arange(n + 1)[None, :] - jnp.asarray(rows)[:, None]  # j - k
    pw = jnp.where(lag >= 0, rho ** jnp.maximum(lag, 0).astype(w.dtype), 0.0)
    term = jnp.concatenate([c.a_ds0 * w[:-1] + (1.0 - c.a_ds0 - rho) * w[1:], w[n:]])
    return pw @ term


def _validate_plan(footsteps, gait):
    check_shape("footsteps", footsteps, (None, 3))
    if np.shape(footsteps)[0] < 3:
        raise ValueError(
            "footsteps: need at least 3 footsteps (two standing feet and one step), "
            f"got {np.shape(footsteps)[0]}"
        )
    check_finite("footsteps", footsteps)
    if not isinstance(gait, Gait):
        raise ValueError(f"gait: expected a dcmjax.Gait, got {type(gait).__name__}")
    validate_once(Gait.validate, gait)


@checked_jit(_validate_plan)
def plan_dcm(footsteps, gait: Gait) -> DcmPlan:
    """Backward recursion of eqs. (5) and (9) over a footstep sequence.

    footsteps: (n+1, 3) rows (x, y, yaw) [m, m, rad], world frame, n >= 2.
    gait: durations and CoM height (traced, differentiable).
    Returns a :class:`DcmPlan`.
    """
    footsteps = jnp.asarray(footsteps)
    w = vrp_waypoints(footsteps, gait)
    c = step_constants(gait)
    n = footsteps.shape[0] - 1
    xi_ds0 = xi_ds0_rows(w, c, jnp.arange(n + 1))
    xi_ss0 = (1.0 - c.g_ss0) * w + c.g_ss0 * xi_ds0  # eq. (5)
    xi_ds0 = xi_ds0.at[0].set(w[0]).at[n].set(w[n])
    xi_ss0 = xi_ss0.at[0].set(w[0]).at[n].set(w[n])
    return DcmPlan(footsteps, w, xi_ss0, xi_ds0)


def phase_at(gait: Gait, n: int, t) -> Phase:
    """Phase of the walk at time ``t`` [s] for n+1 footsteps (see module docstring)."""
    t = jnp.asarray(t)
    t_step = gait.t_step
    tau = t - gait.t_start
    # steps completed: the number of boundaries j * T_step (j = 1 .. n-1) passed, as a count
    # of comparisons with the rounded products would give it; from the quotient, moved by one
    # against those products (boundaries are many roundings apart). No reduction: XLA:CPU
    # compiles one to a kernel of its own, and one solve is mostly such kernels (issue 13).
    k = jnp.clip(jnp.floor(tau / t_step), 0.0, n - 1.0)
    k = k + ((k < n - 1) & (tau >= (k + 1.0) * t_step)) - ((k > 0) & (tau < k * t_step))
    in_walk = (tau >= 0) & (k < n - 1)
    k = jnp.clip(k, 0, n - 2)
    # Round k * T_step on its own and decide the kind once: XLA may contract
    # tau - k * T_step into an FMA in one fusion and not in another, and the kind and the
    # local time would then disagree at a phase boundary (seen inside long scans).
    kt = jax.lax.optimization_barrier(k * t_step)
    loc = jnp.clip(tau - kt, 0.0, t_step)
    kind = jnp.where(tau < 0, START, jnp.where(in_walk, jnp.where(loc >= gait.t_ss, DOUBLE, SINGLE), STOP))
    kind, loc = jax.lax.optimization_barrier((kind.astype(jnp.int32), loc))
    step = jnp.where(tau < 0, 0, jnp.where(in_walk, k.astype(jnp.int32) + 1, n))
    local = select_first(
        [kind == START, kind == SINGLE, kind == DOUBLE],
        [jnp.maximum(t, 0.0), loc, jnp.maximum(loc - gait.t_ss, 0.0)],
        jnp.maximum(tau - (n - 1) * t_step, 0.0),
    )
    return Phase(step.astype(jnp.int32), kind.astype(jnp.int32), local)


class PhaseBoundaries(NamedTuple):
    """What evaluating the DCM at one phase needs (world frame, (3,) each):
    w_i, w_next: VRP waypoints of the current and next foot; w_start, w_first, w_end:
    w_0, w_1 and w_n; xi_ds0_i: xi_{i,DS,0}; xi_ss0_next: xi_{i+1,SS,0}; xi_ss0_first:
    xi_{1,SS,0} (the end of the start phase)."""

    w_i: jnp.ndarray
    w_next: jnp.ndarray
    w_start: jnp.ndarray
    w_first: jnp.ndarray
    w_end: jnp.ndarray
    xi_ds0_i: jnp.ndarray
    xi_ss0_next: jnp.ndarray
    xi_ss0_first: jnp.ndarray


def boundaries_from_plan(plan: DcmPlan, i) -> PhaseBoundaries:
    w = plan.vrp_waypoints
    return PhaseBoundaries(w[i], w[i + 1], w[0], w[1], w[-1], plan.xi_ds0[i], plan.xi_ss0[i + 1], plan.xi_ss0[1])


def boundaries_from_footsteps(footsteps, gait: Gait, i) -> PhaseBoundaries:
    """The same as ``boundaries_from_plan(plan_dcm(footsteps, gait), i)`` for 1 <= i <= n-1,
    computing only the three boundary DCMs needed (the generator tick uses this)."""
    w = vrp_waypoints(footsteps, gait)
    c = step_constants(gait)
    ds = xi_ds0_rows(w, c, jnp.stack([i, i + 1, jnp.ones_like(i)]))
    ss_next = (1.0 - c.g_ss0) * w[i + 1] + c.g_ss0 * ds[1]  # eq. (5); = w_n at i + 1 = n
    ss_first = (1.0 - c.g_ss0) * w[1] + c.g_ss0 * ds[2]
    return PhaseBoundaries(w[i], w[i + 1], w[0], w[1], w[-1], ds[0], ss_next, ss_first)


def _hermite_start(bd: PhaseBoundaries, gait: Gait, s):
    """Start phase: cubic DCM from rest at w_0 to (xi_{1,SS,0}, its SS velocity)."""
    b, T = gait.b, gait.t_start
    w0, w1 = bd.w_start, bd.w_first
    xi1 = bd.xi_ss0_first
    v1 = (xi1 - w1) / b  # DCM velocity at the start of SS_1, eq. (1)
    u = jnp.clip(s / T, 0.0, 1.0)
    h00, h01, h11 = 2 * u**3 - 3 * u**2 + 1, -2 * u**3 + 3 * u**2, u**3 - u**2
    d00, d01, d11 = 6 * u**2 - 6 * u, -6 * u**2 + 6 * u, 3 * u**2 - 2 * u
    xi = h00 * w0 + h01 * xi1 + h11 * T * v1
    xi_dot = (d00 * w0 + d01 * xi1) / T + d11 * v1
    return xi, xi_dot, xi - b * xi_dot


def walking_step(ph: Phase, n: int):
    """Index i of the walking step whose SS/DS formulas apply (clipped to 1..n-1)."""
    return jnp.clip(ph.step, 1, n - 1)


def dcm_from_boundaries(bd: PhaseBoundaries, gait: Gait, ph: Phase) -> DcmState:
    """Evaluate eqs. (3)-(7) (and the start/stop phases) at a known phase."""
    b = gait.b
    # single support, eqs. (3)-(4)
    t_ss_loc = jnp.clip(ph.local_time, 0.0, gait.t_ss)
    g = gamma_ss(t_ss_loc, gait.t_ss, b)
    xi_ss = (1.0 - g) * bd.w_i + g * bd.xi_ds0_i
    # double support, eqs. (6)-(7)
    t_ds_loc = jnp.clip(ph.local_time, 0.0, gait.t_ds)
    a, bb, gd = ds_coefficients(t_ds_loc, gait.t_ds, b)
    xi_ds = a * bd.w_i + bb * bd.w_next + gd * bd.xi_ss0_next
    s = t_ds_loc / gait.t_ds
    v_ds = (1.0 - s) * bd.w_i + s * bd.w_next
    # start and stop
    xi_st, xid_st, v_st = _hermite_start(bd, gait, ph.local_time)

    kind = ph.kind
    phases = [kind == START, kind == SINGLE, kind == DOUBLE]
    xi = select_first(phases, [xi_st, xi_ss, xi_ds], bd.w_end)
    vrp = select_first(phases, [v_st, bd.w_i, v_ds], bd.w_end)
    # eq. (1); in the start phase the VRP is defined from xi_dot, so take xi_dot directly
    xi_dot = jnp.where(kind == START, xid_st, (xi - vrp) / b)
    return DcmState(xi, xi_dot, vrp, ph.step, kind != SINGLE, ph.local_time, kind)


def dcm_from_phase(plan: DcmPlan, gait: Gait, ph: Phase) -> DcmState:
    """Evaluate the plan at a known phase (see :func:`dcm_from_boundaries`)."""
    n = plan.footsteps.shape[0] - 1
    return dcm_from_boundaries(boundaries_from_plan(plan, walking_step(ph, n)), gait, ph)


def _validate_at(plan, gait, t):
    if not isinstance(plan, DcmPlan):
        raise ValueError(f"plan: expected a DcmPlan from plan_dcm, got {type(plan).__name__}")
    if not isinstance(gait, Gait):
        raise ValueError(f"gait: expected a dcmjax.Gait, got {type(gait).__name__}")
    validate_once(Gait.validate, gait)
    check_shape("t", t, ())
    check_finite("t", t)


@checked_jit(_validate_at)
def dcm_at(plan: DcmPlan, gait: Gait, t) -> DcmState:
    """DCM, DCM velocity and VRP of the plan at time ``t`` [s] (scalar; vmap for many).

    Satisfies eq. (1), ``xi_dot = (xi - vrp)/b``, at every t.
    """
    n = plan.footsteps.shape[0] - 1
    return dcm_from_phase(plan, gait, phase_at(gait, n, t))


def walk_duration(gait: Gait, n_footsteps: int):
    """Time from the start until the DCM rests at the final VRP: start + (n-1) steps [s]."""
    return gait.t_start + (n_footsteps - 2) * gait.t_step


def straight_walk(n_steps: int, step_length: float = 0.15, width: float = 0.2, first_stance: str = "right"):
    """Footsteps (n_steps+2, 3) of a straight walk along +x, feet ``width`` apart.

    Row 0 and 1 are the standing feet (row 1 = ``first_stance``), then ``n_steps``
    footsteps each ``step_length`` ahead of the previous one, then a closing step that
    brings the feet side by side.
    """
    if n_steps < 1:
        raise ValueError(f"n_steps: must be >= 1, got {n_steps}")
    side0 = 1.0 if first_stance == "right" else -1.0  # y sign of p_0 (the first swing foot)
    rows = [(0.0, side0 * width / 2, 0.0), (0.0, -side0 * width / 2, 0.0)]
    for k in range(1, n_steps + 1):
        rows.append((k * step_length, (side0 if k % 2 else -side0) * width / 2, 0.0))
    last = rows[-1]
    rows.append((last[0], -last[1], 0.0))
    return np.asarray(rows, dtype=float)
