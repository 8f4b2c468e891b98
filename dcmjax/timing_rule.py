"""The step-timing rule of :mod:`dcmjax.timing` (split out of it): re-time the remaining single
support when the limited footstep cannot leave the DCM error on the ankle set, then adjust the footstep."""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon
from ._validate import check_finite, checked_jit
from .dcm import (
    SINGLE,
    DcmPlan,
    Phase,
    dcm_from_boundaries,
    ds_coefficients,
    gamma_ss,
    walking_step,
)
from .gait import FootShape, Gait
from .push import StepLimits, adjustment_from_error, check_replan, lateral_range, limit_footstep, replanned_terms
from .timing import TimingLimits, _check_set_timed, ankle_terms_timed, boundaries_timed, phase_at_timed


# --- the rule ----------------------------------------------------------------------------------------


class Retiming(NamedTuple):
    """Result of :func:`retime_single_support` (scalars).

    tau: chosen remaining single-support time [s]; changed: bool, tau differs from the
    current one; feasible: bool, some footstep inside the limits leaves the error in the
    ankle set at ``tau``; residual: max(r(u), 0) at ``tau`` [m, footstep space]
    (0 where feasible); residual_current: the same at the current timing.
    """

    tau: jnp.ndarray
    changed: jnp.ndarray
    feasible: jnp.ndarray
    residual: jnp.ndarray
    residual_current: jnp.ndarray


def remaining_time_bounds(local_time, tau_cur, limits: TimingLimits):
    """[tau_lo, tau_hi] of the remaining single support at ``local_time`` [s] (see the
    module docstring): the limits, widened to contain the current remaining time."""
    tau_lo = jnp.maximum(limits.min_ss - local_time, limits.min_remaining)
    tau_hi = limits.max_ss - local_time
    return jnp.minimum(tau_cur, tau_lo), jnp.maximum(tau_cur, tau_hi)


def _axes(foot_vertices):
    """Separating axes (m, 2), unit: +-x, +-y (the limit box) and +- the edge normals of V."""
    e = polygon.edges(foot_vertices)
    nrm = jnp.stack([e[:, 1], -e[:, 0]], axis=-1)
    nrm = nrm / polygon.safe_norm(nrm)[:, None]
    box = jnp.asarray([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0]], foot_vertices.dtype)
    return jnp.concatenate([box, nrm, -nrm])


def limit_box(limits: StepLimits, side):
    """Reachable footstep region of :func:`dcmjax.limit_footstep` (4, 2) in the stance frame
    for a swing foot on ``side`` (+1 left, -1 right), CCW."""
    lat_lo, lat_hi = lateral_range(limits)
    y_a, y_b = side * lat_lo, side * lat_hi
    y0, y1 = jnp.minimum(y_a, y_b), jnp.maximum(y_a, y_b)
    dx = jnp.asarray(limits.max_dx)
    return jnp.stack([jnp.stack([-dx, y0]), jnp.stack([dx, y0]), jnp.stack([dx, y1]), jnp.stack([-dx, y1])])


def retime_single_support(err_w, d_plan, k_step, alpha0, footstep_xy, stance, side_reference_xy,
                          foot_vertices, limits: StepLimits, tau_cur, tau_lo, tau_hi, b, min_gain=0.0) -> Retiming:
    """The timing rule of the module docstring, in closed form (one sample; vmap for many).

    err_w: (2,) xi - w_i, the measured DCM relative to the current VRP waypoint [m];
    d_plan: (2,) xi_{i,DS,0} - w_i of the (reference) plan [m]; k_step: K = f_step / g;
    alpha0: alpha_DS,0; footstep_xy: (2,) the stored adjustable footstep p_{i+1};
    stance: (3,) the stance foot (x, y, yaw); side_reference_xy: (2,) decides the swing
    side as in :func:`limit_footstep`; foot_vertices: (N, 2) virtual foot (stance-foot
    frame); tau_cur, tau_lo, tau_hi: current remaining time and its bounds [s]; b [s];
    min_gain: the re-timing must lower max(r, 0) by more than this [m]
    (:class:`dcmjax.TimingLimits`).
    """
    dtype = jnp.result_type(err_w, foot_vertices)
    rot = polygon.rotation(stance[2])
    to_local = lambda v: rot.T @ v
    e0 = to_local(err_w)
    p0 = k_step * to_local(footstep_xy - stance[:2]) - to_local(d_plan)  # K c(u) = p0 + u e0
    side = jnp.where(to_local(side_reference_xy - stance[:2])[1] >= 0, 1.0, -1.0)
    box = limit_box(limits, side)
    n = _axes(jnp.asarray(foot_vertices, dtype))
    h_v = jnp.max(n @ foot_vertices.T, axis=1)  # support of V
    h_l = jnp.max(n @ box.T, axis=1)  # support of L
    gam = 1.0 - alpha0
    # gap_n(u) = alpha_n + beta_n u  [m]
    alpha = (n @ p0 + gam * h_v) / k_step - h_l
    beta = (n @ e0 - h_v) / k_step
    u_cur, u_lo, u_hi = jnp.exp(tau_cur / b), jnp.exp(tau_lo / b), jnp.exp(tau_hi / b)
    r = lambda u: jnp.max(alpha + beta * u)
    # feasible interval {u : alpha_n + beta_n u <= 0 for all n} in [u_lo, u_hi]
    neg, pos = beta < 0, beta > 0
    root = -alpha / jnp.where(neg | pos, beta, 1.0)
    i_lo = jnp.maximum(u_lo, jnp.max(jnp.where(neg, root, -jnp.inf)))
    i_hi = jnp.minimum(u_hi, jnp.min(jnp.where(pos, root, jnp.inf)))
    flat_ok = jnp.all(jnp.where(neg | pos, True, alpha <= 0))
    feasible = (i_lo <= i_hi) & flat_ok
    u_feas = jnp.clip(u_cur, i_lo, jnp.maximum(i_lo, i_hi))
    # otherwise: the minimum of the upper envelope, at an end or at a crossing of two lines
    da = alpha[None, :] - alpha[:, None]
    db = beta[:, None] - beta[None, :]
    cross = jnp.where(db != 0, da / jnp.where(db != 0, db, 1.0), u_lo)
    cand = jnp.concatenate([jnp.stack([u_lo, u_hi, u_cur]), cross.ravel()])
    cand = jnp.clip(cand, u_lo, u_hi)
    r_c = jnp.max(alpha[None, :] + beta[None, :] * cand[:, None], axis=1)
    scale = jax.lax.stop_gradient(jnp.max(jnp.abs(r_c)) + 1e-12)
    best = r_c <= jnp.min(r_c) + 1e3 * jnp.finfo(dtype).eps * scale
    k = jnp.argmin(jnp.where(best, jnp.abs(cand - u_cur), jnp.inf))
    u_best = cand[k]
    # the current timing counts as feasible to rounding (else a timing put on the boundary
    # by the clip above would be re-timed again at every tick by a rounding residue)
    tol = jax.lax.stop_gradient(64 * jnp.finfo(dtype).eps * (jnp.max(jnp.abs(alpha)) + jnp.max(jnp.abs(beta)) * u_cur))
    r_cur = r(u_cur)
    ok_now = r_cur <= tol
    u_new = jnp.where(feasible, u_feas, u_best)
    res_cur, res_new = jnp.maximum(r_cur, 0.0), jnp.maximum(r(u_new), 0.0)
    changed = ~ok_now & (u_new != u_cur) & (res_cur - res_new > min_gain)
    tau = jnp.where(changed, b * jnp.log(jnp.where(changed, u_new, 1.0)), tau_cur)
    return Retiming(tau, changed, ok_now | feasible, jnp.where(changed, res_new, res_cur), res_cur)


# --- one instant: re-time, then adjust the footstep -----------------------------------------------


class TimedStepAdjustment(NamedTuple):
    """Result of :func:`timed_step_adjustment` (xy, world frame, metres, seconds).

    t_ss_steps: (n+1,) durations after the re-timing; t_ss: the current step's new single
    support [s]; retiming: the :class:`Retiming`; index: the footstep that moves (-1: none);
    footstep: (2,) its new position, inside the limits; dp: (2,) the applied (limited)
    adjustment; f_step: eq. (22) at the new timing; xi_error, xi_error_ankle, xi_error_step:
    (2,) the split of eq. (11) against the re-timed reference.
    """

    t_ss_steps: jnp.ndarray
    t_ss: jnp.ndarray
    retiming: Retiming
    index: jnp.ndarray
    footstep: jnp.ndarray
    dp: jnp.ndarray
    f_step: jnp.ndarray
    xi_error: jnp.ndarray
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray


def retime_and_adjust(footsteps_ref, footsteps, gait: Gait, foot: FootShape, limits: StepLimits,
                      timing_limits: TimingLimits, t_ss_steps, ph: Phase, xi_xy, active, stepping=1.0, replan=0.0):
    """Re-time (where ``active`` and in single support), then adjust the footstep as the
    paper does (``stepping`` scales eq. (22) as in the generator; 0 moves nothing).
    ``footsteps_ref`` gives the reference plan (the generator adds the stumble offset
    there), ``footsteps`` the stored footsteps the adjustment and the limits act on.
    ``replan`` (in [0, 1]): the share of the adjustment that the caller also applies to
    every later footstep (:attr:`dcmjax.GeneratorParams.replan`); the rule and the step
    then use the gain of that joint move (:func:`dcmjax.push.replanned_terms`: in single
    support it is g (1 - alpha_DS,0) for the later footsteps, so K stays independent of
    the timing and the rule keeps its closed form).
    Returns ``(TimedStepAdjustment, ref DcmState at the new timing, AnkleTerms,
    StepAdjustment before the limits)``. Unchecked; the building block of the generator
    tick and of :func:`timed_step_adjustment`."""
    n = footsteps.shape[0] - 1
    T = jnp.asarray(t_ss_steps, footsteps.dtype)
    i = walking_step(ph, n)
    b = gait.b
    bd = boundaries_timed(footsteps_ref, gait, T, i)
    terms = replanned_terms(ankle_terms_timed(footsteps_ref, gait, T, ph), n, replan)
    t_i, loc = T[i], ph.local_time
    tau_cur = jnp.maximum(t_i - loc, 0.0)
    g_cur = gamma_ss(jnp.clip(loc, 0.0, t_i), t_i, b)
    a0 = ds_coefficients(0.0, gait.t_ds, b)[0]
    idx = jnp.clip(terms.index, 0, n)
    stance = footsteps[jnp.clip(terms.stance, 0, n)]
    tau_lo, tau_hi = remaining_time_bounds(loc, tau_cur, timing_limits)
    rt = retime_single_support(xi_xy - bd.w_i[:2], bd.xi_ds0_i[:2] - bd.w_i[:2], terms.f_step / g_cur, a0,
                               footsteps[idx, :2], stance, footsteps[idx, :2], foot.vertices, limits,
                               tau_cur, tau_lo, tau_hi, b, timing_limits.min_gain)
    on = active & (ph.kind == SINGLE) & (terms.index >= 0)
    changed = on & rt.changed
    t_new = jnp.where(changed, loc + rt.tau, t_i)
    T = T.at[i].set(t_new)
    rt = rt._replace(tau=jnp.where(on, rt.tau, tau_cur), changed=changed)
    ref = dcm_from_boundaries(bd, gait._replace(t_ss=t_new), ph)
    terms = replanned_terms(ankle_terms_timed(footsteps_ref, gait, T, ph), n, replan)
    adj = adjustment_from_error(terms, foot, xi_xy - ref.xi[:2])
    target = limit_footstep(footsteps[idx, :2] + stepping * adj.dp, stance, limits, footsteps[idx, :2])
    moves = (terms.index >= 0) & (stepping > 0)
    dp = jnp.where(moves, target - footsteps[idx, :2], 0.0)
    out = TimedStepAdjustment(T, t_new, rt, jnp.where(moves, terms.index, -1), footsteps[idx, :2] + dp, dp,
                              terms.f_step, adj.xi_error, adj.xi_error_ankle, adj.xi_error_step)
    return out, ref, terms, adj


def _check_timed_adjustment(plan, gait, foot, limits, timing_limits, t_ss_steps, t, xi, replan=0.0):
    _check_set_timed(plan, gait, foot, t_ss_steps, t)
    check_replan("replan", replan)
    if not isinstance(limits, StepLimits):
        raise ValueError(f"limits: expected a dcmjax.StepLimits, got {type(limits).__name__}")
    limits.validate()
    if not isinstance(timing_limits, TimingLimits):
        raise ValueError(f"timing_limits: expected a dcmjax.TimingLimits, got {type(timing_limits).__name__}")
    timing_limits.validate()
    if np.shape(xi) not in ((2,), (3,)):
        raise ValueError(f"xi: expected shape (2,) or (3,), got {np.shape(xi)}")
    check_finite("xi", xi)


@checked_jit(_check_timed_adjustment)
def timed_step_adjustment(plan: DcmPlan, gait: Gait, foot: FootShape, limits: StepLimits,
                          timing_limits: TimingLimits, t_ss_steps, t, xi, replan=0.0) -> TimedStepAdjustment:
    """Step timing and location for the measured DCM ``xi`` at time ``t`` (world frame).

    In single support: re-time the remaining single support by the rule of the module
    docstring, then move the adjustable footstep by eq. (22) at the new timing, clipped to
    ``limits``. Moving ``plan.footsteps[index]`` to ``footstep`` and re-planning with the
    returned ``t_ss_steps`` (:func:`dcm_at_timed`, :func:`ankle_set_timed`) leaves the DCM
    error on the boundary of the ankle set wherever ``retiming.feasible`` and the footstep
    moved (rectangular feet), and inside it when nothing had to move. Elsewhere the timing
    is kept and this is :func:`dcmjax.step_adjustment` followed by :func:`dcmjax.limit_footstep`.
    With ``replan`` r in [0, 1] (positional, after ``xi``), the same holds once the caller
    also moves every footstep after ``index`` by r ``dp`` (:attr:`dcmjax.GeneratorParams.replan`).
    """
    feet = plan.footsteps
    T = jnp.asarray(t_ss_steps, feet.dtype)
    ph = phase_at_timed(gait, T, t)
    xi = jnp.asarray(xi)
    out, _, _, _ = retime_and_adjust(feet, feet, gait, foot, limits, timing_limits, T, ph, xi[:2], jnp.asarray(True),
                                     1.0, replan)
    return out
