"""The capturability bounds drawn on the push sweeps (split out of :mod:`dcmjax.capture`):
the paper's Fig. 5 setting, :func:`sweep_bound`, and the bound with step-timing freedom (C7)."""

from __future__ import annotations

import functools
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon
from .push import StepLimits
from .capture import _step_regions, capture_regions, max_push_bound, max_push_bound_union, push_dcm_gain, unit_directions


def _hashable(v):
    """A setting value as a static jit argument: NamedTuples field by field, scalars as floats."""
    if isinstance(v, tuple) and hasattr(v, "_fields"):
        return type(v)(*map(_hashable, v))
    if isinstance(v, (bool, int, str)) or v is None:
        return v
    return float(v)


def _jit_per_setting(fn):
    """``fn(directions_deg, **setting)`` compiled once per setting, as one XLA program.

    The setting (scalars, limits) is static, so the plan and the regions are constants of a
    single program that the persistent compilation cache keeps: a second process skips the
    many small eager dispatches and compilations (about 2 s of a whole LIP sweep). Under a
    transformation that traces the setting (``grad`` w.r.t. the mass), ``fn`` runs as is."""
    import inspect

    sig = inspect.signature(fn)
    jitted = jax.jit(lambda deg, frozen: fn(deg, **dict(frozen)), static_argnums=1)

    @functools.wraps(fn)
    def wrapper(directions_deg, *args, **kwargs):
        setting = sig.bind(directions_deg, *args, **kwargs).arguments
        setting.pop(next(iter(sig.parameters)))
        setting.update(setting.pop("setting", {}))  # the **setting catch-all
        if any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree_util.tree_leaves(setting)):
            return fn(directions_deg, **setting)
        frozen = tuple(sorted((k, _hashable(v)) for k, v in setting.items()))
        return jitted(jnp.asarray(directions_deg, dtype=float), frozen)

    return wrapper


# --- the paper's Fig. 5 setting -----------------------------------------------------------


class PaperBound(NamedTuple):
    """directions_deg (D,), j_max (D,) [N s], xi_rel (2,) [m] (DCM at push start minus
    the stance-foot centre)."""

    directions_deg: jnp.ndarray
    j_max: jnp.ndarray
    xi_rel: jnp.ndarray


def paper_setting(
    n_steps: int = 8,
    mass=76.0,
    com_height=0.9,
    gravity=9.81,
    t_ss=0.5,
    t_ds=0.1,
    push_start=0.05,
    push_duration=0.1,
    foot_length=0.19,
    foot_width=0.095,
    limits: StepLimits = StepLimits(),
    step_dt=None,
    step_length=0.15,
    width=0.2,
):
    """Ingredients of :func:`paper_bound`, a dict: b [s], kappa [m/(N s)], xi_rel (2,) [m],
    step_index (the single support used), stance (its footstep row (x, y, yaw)),
    first_dt, step_dt [s], foot (vertices) and regions K_0..K_N, (N+1, M, 2)."""
    from .dcm import dcm_at, plan_dcm, straight_walk
    from .gait import FootShape, Gait

    gait = Gait(t_ss=t_ss, t_ds=t_ds, com_height=com_height, gravity=gravity)
    feet = straight_walk(10, step_length, width)  # first stance right
    plan = plan_dcm(feet, gait)
    n = feet.shape[0] - 1
    # step i (1..n-1) is a single support on feet[i]; take a right stance mid-walk
    right = [i for i in range(1, n) if feet[i, 1] < 0]
    i = min(right, key=lambda k: abs(k - n / 2))
    t0 = gait.t_start + (i - 1) * gait.t_step + push_start
    xi = dcm_at(plan, gait, t0).xi[:2]
    xi_rel = xi - jnp.asarray(feet[i, :2])
    b = gait.b
    foot = FootShape.rectangle(foot_length, foot_width).vertices
    first_dt = jnp.asarray(t_ss) - jnp.asarray(push_start)
    step_dt = jnp.asarray(t_ss if step_dt is None else step_dt)
    regions = capture_regions(foot, limits, -1.0, first_dt, step_dt, b, n_steps, jnp.asarray(feet[i, 2]))
    return dict(
        b=b,
        kappa=push_dcm_gain(b, mass, push_duration),
        xi_rel=xi_rel,
        stance=feet[i],
        step_index=i,
        first_dt=first_dt,
        step_dt=step_dt,
        foot=foot,
        regions=regions,
    )


def paper_bound(directions_deg=None, n_steps: int = 8, allow_stop: bool = False, **setting) -> PaperBound:
    """Upper bound J_max(theta) [N s] in the paper's Fig. 5 setting.

    TORO: mass 76 kg, CoM height 0.9 m, g = 9.81, T_SS = 0.5 s, T_DS = 0.1 s, real foot
    0.19 x 0.095 m, :class:`StepLimits` defaults; a push of 0.1 s starting 0.05 s into a
    right-stance single support of ``straight_walk(10)`` (the one nearest the middle).
    xi_rel is the planned DCM (``plan_dcm``/``dcm_at``) at the push start relative to
    that stance foot; first_dt = T_SS - 0.05 s, step_dt = T_SS (zero double support).
    ``allow_stop``: use the union K_0 u ... u K_N ("N or fewer steps") instead of K_N.
    Keyword overrides: see :func:`paper_setting`. directions_deg: (D,), default every
    5 degrees.
    """
    if directions_deg is None:
        directions_deg = np.arange(0.0, 360.0, 5.0)
    directions_deg = jnp.asarray(directions_deg, dtype=float)
    st = paper_setting(n_steps=n_steps, **setting)
    rad = jnp.deg2rad(directions_deg)
    if allow_stop:
        j = max_push_bound_union(st["xi_rel"], st["regions"], st["kappa"], rad)
    else:
        j = max_push_bound(st["xi_rel"], st["regions"][-1], st["kappa"], rad)
    return PaperBound(directions_deg, j, st["xi_rel"])


@_jit_per_setting
def sweep_bound(directions_deg, n_steps: int = 8, mass=76.0, com_height=0.9, t_ss=0.5, t_ds=0.1,
                push_start=0.05, push_duration=0.1, limits: StepLimits = StepLimits(), **setting):
    """The bound drawn on the Fig. 5 sweeps, (D,) [N s].

    The simulator's double support lets the CoP use the hull of both feet, which amounts
    to switching feet at any time within the double-support window; and a recovered
    robot may keep walking or stop. So the bound takes, per direction, the largest
    J_max over the "N or fewer steps" regions (``allow_stop``) built with the earliest
    and the latest switch times: first step after T_SS - t_push or T_SS - t_push + T_DS,
    later steps every T_SS or T_SS + T_DS. (The exact set is a union over per-step
    switch times; the extremes are what is computed here.)
    """
    st = paper_setting(n_steps=n_steps, mass=mass, com_height=com_height, t_ss=t_ss, t_ds=t_ds,
                       push_start=push_start, push_duration=push_duration, limits=limits, **setting)
    rad = jnp.deg2rad(jnp.asarray(directions_deg, dtype=float))
    best = None
    for extra_first in (0.0, t_ds):
        for step_dt in (t_ss, t_ss + t_ds):
            regions = capture_regions(st["foot"], limits, -1.0, st["first_dt"] + extra_first, jnp.asarray(step_dt),
                                      st["b"], n_steps, jnp.asarray(st["stance"][2]))
            j = max_push_bound_union(st["xi_rel"], regions, st["kappa"], rad)
            best = j if best is None else jnp.maximum(best, j)
    return best


# --- step-timing freedom (issue 12) ---------------------------------------------------------
#
# (C7) With the time of every step free in an interval, dt_j in [lo_j, hi_j] (a_j =
# e^{-dt_j/b} in [e^{-hi_j/b}, e^{-lo_j/b}]), the set of DCMs that some timing captures in
# N steps is the union U_N of the K_N of (C3) over all timings. It is convex: for a fixed
# inner set X = R (+) U_{N-1}, the level S(a) = a X (+) (1 - a) F is Minkowski-affine in a
# (for convex X and F), so the union over a in [a_lo, a_hi] is conv(S(a_lo) u S(a_hi)),
# and the Minkowski sum distributes over the union of the inner level; induction on N.
# A convex set is its support function, and the support of a union is the max, so by (C4)
#
#     h_{U_N}(d) = h_F(d) + V_1(d),
#     V_j(d) = max_{a in [a_lo_j, a_hi_j]} a (h_{R_j}(d) + V_{j+1}(d)),   V_{N+1} = 0,
#
# i.e. a_hi where the bracket is positive, a_lo where it is negative: each step as early as
# allowed in the directions where its reachable region helps (forward, backward, outward)
# and as late as allowed where it hurts (towards the stance side). Sampled on M directions,
# {x : <x, d_m> <= h(d_m)} is an outer polygon of U_N, so the push bound computed from it
# (:func:`max_push_bound_halfspaces`) is an upper bound (the sampling error is of relative
# order (pi/M)^2). With lo = hi this is the fixed schedule of (C4) (tested).


def support_directions(n_dirs: int = 720):
    """Unit directions (M, 2), evenly spaced from angle 0."""
    ang = jnp.arange(n_dirs) * (2.0 * np.pi / n_dirs)
    return jnp.stack([jnp.cos(ang), jnp.sin(ang)], axis=-1)


@functools.partial(jax.jit, static_argnames=("n_steps", "n_dirs"))
def capture_supports_timing(foot_vertices, limits: StepLimits, stance_side, first_dt_range, step_dt_range, b,
                            n_steps: int, yaw=0.0, n_dirs: int = 720):
    """Support values of U_0, ..., U_N of (C7) (N+1, M) on :func:`support_directions` (M, 2).

    foot_vertices (nF, 2), limits, stance_side, b, yaw: as in :func:`capture_region`;
    first_dt_range: (2,) [lo, hi] time to the first touchdown [s]; step_dt_range: (2,)
    [lo, hi] time between further touchdowns [s] (0 <= lo <= hi). Directions and supports
    are in world-aligned axes centred on the stance foot (the region rotated by ``yaw``).
    Returns ``(supports, directions)``.
    """
    dirs = support_directions(n_dirs)
    local = polygon.rotate(dirs, -yaw)  # the regions live in the stance-foot frame
    h_f = jnp.max(local @ jnp.asarray(foot_vertices).T, axis=1)
    r = _step_regions(limits, jnp.asarray(stance_side), max(n_steps, 1))
    h_r = jnp.max(jnp.einsum("md,jvd->jmv", local, r), axis=2)  # (N, M)
    a_first = jnp.exp(-jnp.asarray(first_dt_range)[::-1] / b)  # [a_lo, a_hi]
    a_step = jnp.exp(-jnp.asarray(step_dt_range)[::-1] / b)
    rows = [h_f]
    for k in range(1, n_steps + 1):  # U_k: k steps
        v = jnp.zeros_like(h_f)
        for j in range(k, 0, -1):
            a_lo, a_hi = (a_first if j == 1 else a_step)
            x = h_r[j - 1] + v
            v = a_hi * jnp.maximum(x, 0.0) + a_lo * jnp.minimum(x, 0.0)
        rows.append(h_f + v)
    return jnp.stack(rows), dirs


@jax.jit
def max_push_bound_halfspaces(xi_rel, normals, supports, kappa, directions_rad):
    """J_max(theta) [N s], (D,), for the union of the convex regions {x : normals x <=
    supports_k} (normals (M, 2), supports (K, M)): the end of the connected part of
    {J >= 0 : xi_rel + kappa J u(theta) in one of them} that contains J = 0 (0 if none
    contains xi_rel), as :func:`max_push_bound_union` does for vertex polygons."""
    xi_rel, normals, supports = jnp.asarray(xi_rel), jnp.asarray(normals), jnp.asarray(supports)
    n_regions = supports.shape[0]
    slack = supports - (normals @ xi_rel)[None, :]  # (K, M), >= 0 where xi_rel satisfies it

    def one(u):
        rate = kappa * (normals @ u)  # (M,)
        up, lo = rate > 0, rate < 0
        t = slack / jnp.where(up | lo, rate, 1.0)[None, :]
        t_out = jnp.min(jnp.where(up[None, :], t, jnp.inf), axis=1)
        t_in = jnp.maximum(jnp.max(jnp.where(lo[None, :], t, -jnp.inf), axis=1), 0.0)
        par_ok = jnp.all(jnp.where((up | lo)[None, :], True, slack >= 0), axis=1)
        hit = par_ok & (t_in <= t_out)
        reach = jnp.zeros((), slack.dtype)
        reached = jnp.zeros((), bool)
        for _ in range(n_regions):
            ok = hit & (t_in <= reach)
            reached = reached | jnp.any(ok)
            reach = jnp.maximum(reach, jnp.max(jnp.where(ok, t_out, 0.0)))
        return jnp.where(reached, reach, 0.0)

    return jax.vmap(one)(unit_directions(directions_rad))


def timing_dt_ranges(timing_limits, t_ss=0.5, t_ds=0.1, push_start=0.05):
    """The touchdown-time ranges of the bound with timing freedom, ``(first (2,), step (2,))``
    [s], for :class:`dcmjax.TimingLimits` (``min_ss``, ``max_ss``, ``min_remaining``) as
    the generator applies them (:mod:`dcmjax.timing`): the first touchdown no earlier than
    max(min_ss, push_start + min_remaining) into the single support, every single support in
    [min_ss, max_ss] (widened to contain T_SS, which is always allowed), and, as in
    :func:`sweep_bound`, a foot switch anywhere in the double support after it."""
    lo_ss = min(float(timing_limits.min_ss), t_ss)
    hi_ss = max(float(timing_limits.max_ss), t_ss)
    first_lo = min(max(float(timing_limits.min_ss), push_start + float(timing_limits.min_remaining)), t_ss) - push_start
    first = np.array([first_lo, hi_ss - push_start + t_ds])
    step = np.array([lo_ss, hi_ss + t_ds])
    return first, step


@_jit_per_setting
def sweep_bound_timing(directions_deg, timing_limits=None, n_steps: int = 8, mass=76.0, com_height=0.9, t_ss=0.5,
                       t_ds=0.1, push_start=0.05, push_duration=0.1, limits: StepLimits = StepLimits(),
                       n_dirs: int = 720, **setting):
    """The bound of :func:`sweep_bound` with step-timing freedom in ``timing_limits``
    (default :class:`dcmjax.TimingLimits`): the "N or fewer steps" union of (C7) with the
    ranges of :func:`timing_dt_ranges`, (D,) [N s]. It is >= :func:`sweep_bound` (its ranges
    contain the fixed schedule's extremes)."""
    from .timing import TimingLimits

    timing_limits = TimingLimits() if timing_limits is None else timing_limits
    st = paper_setting(n_steps=n_steps, mass=mass, com_height=com_height, t_ss=t_ss, t_ds=t_ds,
                       push_start=push_start, push_duration=push_duration, limits=limits, **setting)
    first, step = timing_dt_ranges(timing_limits, t_ss, t_ds, push_start)
    h, dirs = capture_supports_timing(st["foot"], limits, -1.0, jnp.asarray(first), jnp.asarray(step), st["b"],
                                      n_steps, jnp.asarray(st["stance"][2]), n_dirs)
    rad = jnp.deg2rad(jnp.asarray(directions_deg, dtype=float))
    return max_push_bound_halfspaces(st["xi_rel"], dirs, h, st["kappa"], rad)
