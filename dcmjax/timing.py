"""Step-timing adaptation: re-time the remaining single support when the adjusted footstep
leaves the kinematic limits (the paper's future work, Sec. VI; issue 12).

Timing
------
A walk's timing is the single-support duration of every walking step, ``t_ss_steps``
(n+1,) [s]: entry k is T_SS of step k (k = 1..n-1; entries 0 and n are unused and kept at
the nominal value). The double support and the start phase keep their durations. With
all entries equal to ``gait.t_ss`` every function here gives what its counterpart in
:mod:`dcmjax.dcm` / :mod:`dcmjax.push` gives (to rounding; tested).

Re-timed plan
-------------
With per-step durations the backward recursion of eqs. (5) and (9) keeps its form,
with gamma_SS,0 of step k replaced by G_k = exp(-T_k / b) and rho_k = gamma_DS,0 G_k:

    xi_{k,DS,0} = alpha_DS,0 w_k + (1 - alpha_DS,0 - rho_{k+1}) w_{k+1} + rho_{k+1} xi_{k+1,DS,0},
    xi_{k,SS,0} = (1 - G_k) w_k + G_k xi_{k,DS,0},

and during the single support of step i, with the remaining time tau = T_i - t_loc,

    xi(t) = w_i + e^{-tau/b} (xi_{i,DS,0} - w_i)                              (eqs. (3), (4))

so the reference satisfies eq. (1) and is continuous at every phase boundary, the moved
touchdown included. xi_{i,DS,0} depends only on the durations of the steps *after* i:
shortening the current single support changes the current reference DCM only through
e^{-tau/b}. The ankle set and f_step keep eqs. (15) and (24) with g = e^{-tau/b}:

    c(tau) = 1 - g + g alpha_DS,0,     f_step(tau) = g K,

K = d xi_{i,DS,0} / d p_{i+1} (the end-of-walk terms of ``push.py`` included).

The rule
--------
Write u = e^{tau/b} (>= 1). The footsteps that leave the DCM error xi~(tau) = xi - xi_ref(tau)
on or inside the ankle set, {p : xi~(tau) - f_step(tau) (p - p_nom) in c(tau) V}, form the polygon

    P(u) = p_nom + (u (xi - w_i) - (xi_{i,DS,0} - w_i)) / K  (+)  ((u - (1 - alpha_DS,0)) / K) (-V)

(V the virtual foot in the stance frame): its centre and its scale are *affine in u*.
Against the reachable region L of :func:`dcmjax.limit_footstep` (a box in the stance
frame), the separating-axis gaps gap_n(u) = min_{p in P(u)} n.p - max_{l in L} n.l over
the axes n of both polygons are then affine in u, and

    r(u) = max_n gap_n(u)    [m, footstep space]

is a convex, piecewise-linear function: r(u) <= 0 exactly when some footstep inside the
limits leaves the error in the ankle set. Times K it is the DCM error left at touchdown
beyond what the virtual foot and the limited step remove, along the worst axis. The rule:

1. if the current timing is feasible (r(u_cur) <= 0): keep it (the paper's footstep
   adjustment alone; nothing changes while no footstep hits a limit);
2. else, if some u in the bounds is feasible: the feasible u closest to the current one
   (the interval {r <= 0} in closed form from the affine gaps), i.e. the smallest change
   of the step duration that makes the adjusted footstep feasible; the footstep then lies
   on a limit and the remaining error on the ankle set's boundary;
3. else: the u that minimises r (the minimum of an upper envelope of lines, at an end of
   the bounds or at a crossing of two lines: closed form), closest to the current one
   among ties.

No iteration, no Python branch on traced values; gradients flow through the selected
candidate. The bounds on the remaining time tau at local time t_loc (:class:`TimingLimits`):
tau in [max(min_ss - t_loc, min_remaining), max_ss - t_loc], widened to contain the
current remaining time (the stored timing is always allowed, so the bounds never force a
change late in the swing). The footstep is then chosen as in the paper (projection onto
the ankle set of the new timing, clipped by :func:`limit_footstep`); for rectangular
virtual feet, clipping the projection lands inside P(u) whenever P(u) meets L, so rule 2
leaves the error exactly on the ankle set's boundary (tested); for other convex feet the
clip may leave a residual of the order of the polygon's deviation from a box.

Only the single support re-times: in double support (where the adjustable footstep is
p_{i+2}) the timing is left alone, and the next single support re-times if needed.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ._select import select_first
from ._validate import check_nonnegative, check_positive, check_shape, checked_jit
from .dcm import (
    DOUBLE,
    SINGLE,
    START,
    STOP,
    DcmPlan,
    DcmState,
    Phase,
    PhaseBoundaries,
    dcm_from_boundaries,
    ds_coefficients,
    gamma_ss,
    vrp_waypoints,
    walking_step,
)
from .gait import FootShape, Gait
from .push import AnkleTerms, assemble_terms, ankle_polygon


class TimingLimits(NamedTuple):
    """Bounds on a re-timed single support [s] (traced leaves).

    min_ss: shortest single support (lift-off to touchdown) the swing foot can meet.
    max_ss: longest single support.
    min_remaining: shortest remaining swing time a re-timing may ask for (the swing foot
        needs some time to reach a new target); the stored timing is always allowed.
    min_gain: hysteresis [m, footstep space]: a re-timing must lower the residual
        max(r(u), 0) of the rule by more than this (0: any gain, the exact rule). On a
        robot whose DCM is measured with noise, a small margin stops the timing from
        jumping between the ends of its range where r is nearly flat.
    """

    min_ss: float = 0.3
    max_ss: float = 0.7
    min_remaining: float = 0.1
    min_gain: float = 0.0

    def validate(self) -> "TimingLimits":
        for name in self._fields:
            check_shape(f"timing_limits.{name}", getattr(self, name), ())
            (check_nonnegative if name == "min_gain" else check_positive)(f"timing_limits.{name}", getattr(self, name))
        lo, hi = np.asarray(self.min_ss), np.asarray(self.max_ss)
        try:
            bad = bool(lo > hi)
        except Exception:  # traced
            bad = False
        if bad:
            raise ValueError(f"timing_limits.max_ss: must be >= min_ss ({self.min_ss}), got {self.max_ss}")
        return self


def limits_from_option(values) -> "TimingLimits | None":
    """A command's ``--timing-limits MIN_SS MAX_SS MIN_REMAINING [MIN_GAIN]`` as checked
    :class:`TimingLimits`, or None where the option was not given."""
    if values is None:
        return None
    if len(values) not in (3, 4):
        raise ValueError(f"--timing-limits: expected MIN_SS MAX_SS MIN_REMAINING [MIN_GAIN], got {len(values)} values")
    return TimingLimits(*map(float, values)).validate()


def nominal_durations(gait: Gait, n_footsteps: int):
    """``t_ss_steps`` (n+1,) of the plain walk: every entry ``gait.t_ss``."""
    return jnp.full((n_footsteps,), jnp.asarray(gait.t_ss, dtype=jnp.result_type(float)))


# --- phase ---------------------------------------------------------------------------------


def phase_at_timed(gait: Gait, t_ss_steps, t) -> Phase:
    """Phase of the walk at time ``t`` [s] with per-step single supports ``t_ss_steps``
    (n+1,); :func:`dcmjax.dcm.phase_at` for equal durations (see ``dcm.py`` for the phases).

    Written as phase_at plus the accumulated changes C_j = sum_{m<=j} (T_m - T_SS): with
    no change every comparison and subtraction is phase_at's, bit for bit, so a re-timed
    walk whose timing never changed switches phases at the same ticks."""
    T = jnp.asarray(t_ss_steps)
    n = T.shape[0] - 1
    t = jnp.asarray(t)
    t_step = gait.t_step
    d_t = T - gait.t_ss  # exactly 0 where a step keeps its duration
    c = jnp.concatenate([jnp.zeros((1,), d_t.dtype), jnp.cumsum(d_t[1:n])])  # C_0 .. C_{n-1}
    tau = t - gait.t_start
    js = jnp.arange(1, n)
    k = jnp.sum(tau >= js * t_step + c[js]).astype(t_step.dtype)
    in_walk = (tau >= 0) & (k < n - 1)
    k = jnp.clip(k, 0, n - 2)
    ki = k.astype(jnp.int32)
    # as in phase_at: k T_step rounded on its own, the kind decided once
    kt = jax.lax.optimization_barrier(k * t_step) + c[ki]
    t_k = T[ki + 1]
    loc = jnp.clip(tau - kt, 0.0, t_k + gait.t_ds)
    kind = jnp.where(tau < 0, START, jnp.where(in_walk, jnp.where(loc >= t_k, DOUBLE, SINGLE), STOP))
    kind, loc = jax.lax.optimization_barrier((kind.astype(jnp.int32), loc))
    step = jnp.where(tau < 0, 0, jnp.where(in_walk, ki + 1, n))
    local = select_first(
        [kind == START, kind == SINGLE, kind == DOUBLE],
        [jnp.maximum(t, 0.0), loc, jnp.maximum(loc - t_k, 0.0)],
        jnp.maximum(tau - ((n - 1) * t_step + c[n - 1]), 0.0),
    )
    return Phase(step.astype(jnp.int32), kind.astype(jnp.int32), local)


def walk_duration_timed(gait: Gait, t_ss_steps):
    """Time from the start until the DCM rests at the final VRP [s]."""
    T = jnp.asarray(t_ss_steps)
    n = T.shape[0] - 1
    return gait.t_start + jnp.sum(T[1:n]) + (n - 1) * gait.t_ds


# --- plan ------------------------------------------------------------------------------------


def _timing_constants(gait: Gait, T):
    """alpha_DS,0, beta_DS,0, gamma_DS,0, G_k = exp(-T_k/b) (n+1,), and the cumulative
    exponent lam_j = sum_{m=1}^{j} (T_DS + T_m)/b (n+1,), lam_0 = 0."""
    b = gait.b
    a0, b0, g0 = ds_coefficients(0.0, gait.t_ds, b)
    G = jnp.exp(-T / b)
    lam = jnp.concatenate([jnp.zeros((1,), T.dtype), jnp.cumsum((gait.t_ds + T[1:]) / b)])
    return a0, b0, g0, G, lam


def xi_ds0_rows_timed(w, gait: Gait, t_ss_steps, rows):
    """xi_{k,DS,0} (R, 3) for the steps ``rows`` (R,), 1 <= k <= n, per-step durations
    (the recursion in the module docstring, unrolled as a weighted sum like
    :func:`dcmjax.dcm.xi_ds0_rows`: weight of term_j = prod_{m=k+1}^{j} rho_m)."""
    T = jnp.asarray(t_ss_steps, w.dtype)
    n = w.shape[0] - 1
    a0, _, g0, G, lam = _timing_constants(gait, T)
    rho = g0 * G
    rows = jnp.asarray(rows)
    lag = jnp.arange(n + 1)[None, :] - rows[:, None]
    expo = jnp.maximum(lam[None, :] - lam[rows][:, None], 0.0)
    pw = jnp.where(lag >= 0, jnp.exp(-expo), 0.0)
    term = jnp.concatenate([a0 * w[:-1] + (1.0 - a0 - rho[1:])[:, None] * w[1:], w[n:]])
    return pw @ term


def _validate_plan_timed(footsteps, gait, t_ss_steps):
    from .dcm import _validate_plan

    _validate_plan(footsteps, gait)
    check_shape("t_ss_steps", t_ss_steps, (np.shape(footsteps)[0],))
    check_positive("t_ss_steps", t_ss_steps)


@checked_jit(_validate_plan_timed)
def plan_dcm_timed(footsteps, gait: Gait, t_ss_steps) -> DcmPlan:
    """:func:`dcmjax.plan_dcm` with per-step single supports ``t_ss_steps`` (n+1,) [s].

    Returns a :class:`dcmjax.DcmPlan`; evaluate it with :func:`dcm_at_timed` and the same
    durations."""
    footsteps = jnp.asarray(footsteps)
    T = jnp.asarray(t_ss_steps, footsteps.dtype)
    w = vrp_waypoints(footsteps, gait)
    n = footsteps.shape[0] - 1
    G = jnp.exp(-T / gait.b)
    xi_ds0 = xi_ds0_rows_timed(w, gait, T, jnp.arange(n + 1))
    xi_ss0 = (1.0 - G)[:, None] * w + G[:, None] * xi_ds0  # eq. (5), per step
    xi_ds0 = xi_ds0.at[0].set(w[0]).at[n].set(w[n])
    xi_ss0 = xi_ss0.at[0].set(w[0]).at[n].set(w[n])
    return DcmPlan(footsteps, w, xi_ss0, xi_ds0)


def boundaries_timed(footsteps, gait: Gait, t_ss_steps, i) -> PhaseBoundaries:
    """:func:`dcmjax.dcm.boundaries_from_footsteps` with per-step durations (1 <= i <= n-1)."""
    w = vrp_waypoints(footsteps, gait)
    T = jnp.asarray(t_ss_steps, w.dtype)
    G = jnp.exp(-T / gait.b)
    ds = xi_ds0_rows_timed(w, gait, T, jnp.stack([i, i + 1, jnp.ones_like(i)]))
    ss_next = (1.0 - G[i + 1]) * w[i + 1] + G[i + 1] * ds[1]  # = w_n at i + 1 = n (ds[1] = w_n)
    n = footsteps.shape[0] - 1
    ss_next = jnp.where(i + 1 >= n, w[n], ss_next)
    ss_first = (1.0 - G[1]) * w[1] + G[1] * ds[2]
    return PhaseBoundaries(w[i], w[i + 1], w[0], w[1], w[-1], ds[0], ss_next, ss_first)


def dcm_from_phase_timed(footsteps, gait: Gait, t_ss_steps, ph: Phase) -> DcmState:
    """The re-timed reference at a known phase (single support of step i lasts T_i)."""
    n = footsteps.shape[0] - 1
    i = walking_step(ph, n)
    bd = boundaries_timed(footsteps, gait, t_ss_steps, i)
    return dcm_from_boundaries(bd, gait._replace(t_ss=jnp.asarray(t_ss_steps)[i]), ph)


def _validate_at_timed(plan, gait, t_ss_steps, t):
    from .dcm import _validate_at

    _validate_at(plan, gait, t)
    check_shape("t_ss_steps", t_ss_steps, (plan.footsteps.shape[0],))
    check_positive("t_ss_steps", t_ss_steps)


@checked_jit(_validate_at_timed)
def dcm_at_timed(plan: DcmPlan, gait: Gait, t_ss_steps, t) -> DcmState:
    """DCM, DCM velocity and VRP at time ``t`` of a walk with per-step single supports
    ``t_ss_steps`` (n+1,); satisfies eq. (1) at every t. ``plan`` gives the footsteps (the
    boundary DCMs are recomputed for these durations, so a plan from :func:`dcmjax.plan_dcm`
    works as well as one from :func:`plan_dcm_timed`)."""
    T = jnp.asarray(t_ss_steps, plan.footsteps.dtype)
    return dcm_from_phase_timed(plan.footsteps, gait, T, phase_at_timed(gait, T, t))


# --- ankle set and f_step -------------------------------------------------------------------------


def ankle_terms_timed(footsteps, gait: Gait, t_ss_steps, ph: Phase) -> AnkleTerms:
    """:func:`dcmjax.push.ankle_terms` for per-step single supports (n+1,).

    The same partial derivatives (eqs. (15), (20), (24), (26) and the end-of-walk factors of
    ``push.py``), with gamma_SS,0 of step k replaced by G_k = exp(-T_k/b) and, in the
    single support of step i, g = exp((t_loc - T_i)/b)."""
    n = footsteps.shape[0] - 1
    yaw = footsteps[:, 2]
    T = jnp.asarray(t_ss_steps, footsteps.dtype)
    b = gait.b
    a0, b0, g0, G, lam = _timing_constants(gait, T)
    rho_prod_to_end = lambda j: jnp.exp(-jnp.maximum(lam[n - 1] - lam[jnp.clip(j, 0, n)], 0.0))  # prod_{m=j+1}^{n-1}
    i = jnp.clip(ph.step, 1, n - 1)

    def sigma(k):  # d xi_{k,SS,0} / d w_k; the final rest point: 1
        kk = jnp.clip(k, 0, n)
        return jnp.where(k >= n, 1.0, (1.0 - G[kk]) + G[kk] * a0)

    def footstep_gain(k, d_k, d_n):
        return jnp.where(k >= n, 0.5 * d_k, jnp.where(k == n - 1, d_k + 0.5 * d_n, d_k))

    # single support of step i
    t_i = T[i]
    g = gamma_ss(jnp.clip(ph.local_time, 0.0, t_i), t_i, b)
    c_ss = 1.0 - g + g * a0
    d_n_ss = g * rho_prod_to_end(i) * (1.0 - a0)
    f_ss = footstep_gain(i + 1, g * (b0 + g0 * sigma(i + 1)), d_n_ss)
    # double support of step i
    a, bb, gd = ds_coefficients(jnp.clip(ph.local_time, 0.0, gait.t_ds), gait.t_ds, b)
    g_next = G[jnp.minimum(i + 1, n)]
    c_ds_next = bb + gd * sigma(i + 1)
    d_n_ds = gd * g_next * rho_prod_to_end(i + 1) * (1.0 - a0)
    f_ds = footstep_gain(i + 2, gd * g_next * (b0 + g0 * sigma(i + 2)), d_n_ds)

    return assemble_terms(ph.kind, i, n, yaw, sigma(1), c_ss, a, c_ds_next, f_ss, f_ds, g)


def _check_set_timed(plan, gait, foot, t_ss_steps, t):
    _validate_at_timed(plan, gait, t_ss_steps, t)
    if not isinstance(foot, FootShape):
        raise ValueError(f"foot: expected a dcmjax.FootShape, got {type(foot).__name__}")
    foot.validate()


@checked_jit(_check_set_timed)
def ankle_set_timed(plan: DcmPlan, gait: Gait, foot: FootShape, t_ss_steps, t):
    """Ankle-correctable DCM error set (2N, 2) [m] of the re-timed walk at time t, relative
    to the re-timed reference (:func:`dcm_at_timed`); :func:`dcmjax.ankle_set` otherwise."""
    T = jnp.asarray(t_ss_steps, plan.footsteps.dtype)
    return ankle_polygon(ankle_terms_timed(plan.footsteps, gait, T, phase_at_timed(gait, T, t)), foot)


# moved to :mod:`dcmjax.timing_rule` (one job a module); still reachable from here
_MOVED = ('Retiming', 'remaining_time_bounds', '_axes', 'limit_box', 'retime_single_support', 'TimedStepAdjustment', 'retime_and_adjust', '_check_timed_adjustment', 'timed_step_adjustment')


def __getattr__(name):
    if name in _MOVED:
        from . import timing_rule

        return getattr(timing_rule, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
