"""Analytic N-step capturability of the linear inverted pendulum, as an upper bound on
the maximum recoverable push.

Koolen, de Boer, Rebula, Goswami and Pratt, "Capturability-based analysis and control
of legged locomotion, Part 1: Theory and application to three simple gait models",
IJRR 31(9), 2012: their second model (3D LIP with a finite-sized foot). Their N-step
capturability regions are written here for a polygonal foot and a rectangular,
side-dependent reachable region, as convex polygons with fixed vertex counts, so that
everything jit-compiles, vmaps and differentiates. Equation labels (C1)-(C6) refer to
this docstring.

Model
-----
Linear inverted pendulum (LIP) with time constant ``b = sqrt(dz/g)``. Its DCM (the
instantaneous capture point) obeys (eq. (1) of Mesesan et al.; the LIP of Koolen et al.)

    xi_dot = (xi - v) / b,                                                    (C1)

with the CoP/VRP ``v(t)`` anywhere inside the *real* stance foot polygon ``F`` (a convex
polygon in the stance-foot frame, centred on the foot centre). A step is instantaneous
(zero double support, the upper-bound idealisation) and places the new foot, parallel
to the stance foot, anywhere in the reachable region ``R_s`` given in the stance-foot
frame (``s = +1``: the new foot goes to the left, ``y > 0``; ``-1``: to the right)::

    x in [-max_dx, max_dx],   s*y in [lat_lo, lat_hi],
    lat_lo = max(min_width, nominal_width - max_dy),
    lat_hi = max(nominal_width + max_dy, lat_lo)

(the kinematic limits of :func:`dcmjax.limit_footstep`). Sides alternate. The first step
happens ``first_dt`` after the reference instant (remaining swing time), each further
step ``step_dt`` after the previous one (minimum step time, e.g. T_SS).

One interval, exactly (C2)
--------------------------
Integrating (C1) over ``[0, dt]`` from ``xi0`` with any measurable ``v(t)`` in ``F``::

    xi(dt) = e^{dt/b} xi0 - int_0^dt (1/b) e^{(dt-s)/b} v(s) ds
           = v_avg + (xi0 - v_avg) e^{dt/b},                                  (C2)

    v_avg = int_0^dt w(s) v(s) ds,   w(s) = e^{(dt-s)/b} / (b (e^{dt/b} - 1)) >= 0,

and ``int w = 1``: ``v_avg`` is a weighted mean of points of ``F``, hence in ``F``
(convex, closed); conversely every point of ``F`` is reached by a constant CoP. So the
set of DCMs reachable at ``dt`` is exactly ``e^{dt/b} xi0 - (e^{dt/b} - 1) F``, and only
``v_avg`` matters: the CoP history inside an interval is irrelevant.

Recursion (C3)
--------------
``K_0 = F``: from ``xi in F`` the constant CoP ``v = xi`` holds the DCM (and the CoM
converges to it); from ``xi`` outside, a separating direction ``u`` with
``<xi,u> > h_F(u)`` gives ``d/dt <xi,u> >= (<xi,u> - h_F(u))/b > 0`` for every
admissible CoP, so the DCM diverges (the 0-step region of Koolen et al.).

A DCM ``xi0`` (relative to the stance-foot centre, stance on side ``sigma``) can be
stopped by taking N steps on this schedule iff some ``v_avg in F`` and a footstep ``r in R_{-sigma}`` put
``xi(dt) - r`` into ``K_{N-1}`` of the new stance (side ``-sigma``). With (C2) and
``a = e^{-dt/b}``: ``xi0 = a (r + k) + (1 - a) v_avg``, i.e. ::

    K_N^sigma = a (R_{-sigma} (+) K_{N-1}^{-sigma}) (+) (1 - a) F             (C3)

(``(+)`` the Minkowski sum; Koolen et al. do the same recursion for a disc-shaped
reachable region). This is exact for the model above (an "iff"), because (C2) is exact
and all sets are convex. It is built from the inside out: the inner N-1 levels use
``a = e^{-step_dt/b}``, the outermost one ``a_1 = e^{-first_dt/b}``.

Unrolled, and with ``lambda F (+) mu F = (lambda + mu) F`` for convex F (the F
coefficients of all levels add up to 1), (C3) is the closed form ::

    K_N = F (+) c_1 R_1 (+) c_2 R_2 (+) ... (+) c_N R_N,   c_j = a_1 a^{j-1},   (C4)

with ``R_j`` the reachable region of the j-th step (R_{-sigma}, R_{sigma}, ...): in
support functions ``h_{K_N}(u) = h_F(u) + sum_j c_j h_{R_j}(u)``. Hence successive
regions differ by ``h_{K_N} - h_{K_{N-1}} = a_1 a^{N-1} h_{R_N}``: ``K_N`` converges
geometrically (``a = 0.19`` for T_SS = 0.5 s, b = 0.303 s) to
``K_inf = F (+) a_1/(1 - a^2) (R_{-sigma} (+) a R_sigma)``, which does not depend on
the terminal set ``K_0``: it is the set from which the robot can keep stepping on this
schedule forever without the DCM diverging. :func:`capture_region` evaluates (C4) (one
Minkowski sum, nF + 4N vertices), :func:`capture_region_recursive` the literal
recursion (C3) (nF + N (4 + nF) vertices); the tests check that they agree.

*Nesting.* By (C4), ``K_{N-1} subset K_N`` iff ``h_{R_N} >= 0``, i.e. iff the reachable
region contains the stance-foot centre (stepping "in place" allowed, as with Koolen's
disc). With ``min_width > 0`` it does not: (C3) forces every step, and a forced step to
the left shrinks the region on the right: for a right stance and a rectangular foot of
half width ``w``, ``min_y K_1 = a_1 lat_lo - w`` against ``-w`` for ``K_0``.
Koolen's "N *or fewer* steps" region is then the union ``K_0 u K_1 u ... u K_N``
(stopping after k <= N steps on the same schedule; the union propagates through (C3)
because the Minkowski sum distributes over unions). :func:`capture_regions` returns them
stacked, :func:`max_push_bound_union` the push bound in the union.

Push (C5)
---------
A constant force ``f = J/tau`` (impulse ``J`` [N s], duration ``tau`` [s]) on the CoM
of mass ``m`` enters the LIP as ``x_ddot = (x - v)/b^2 + f/m``, so with ``xi = x + b x_dot``

    xi_dot = (xi - v)/b + b f/m.

By linearity the push adds to the unpushed solution, at the push end,

    dxi(tau) = int_0^tau e^{(tau-s)/b} b f/m ds = b^2 J/(m tau) (e^{tau/b} - 1),

and ``xi(t) = e^{t/b} (xi0 + e^{-tau/b} dxi(tau)) - int_0^t ...v...`` for ``t >= tau``:
with *the same CoP trajectory* (used optimally during the push as well, where it again
enters only through its weighted mean (C2), like in any other interval) the pushed
system from ``xi0`` and the unpushed one from the push-start DCM ::

    xi0 + kappa J u,   kappa = b^2/(m tau) (1 - e^{-tau/b})   [m/(N s)]      (C5)

coincide for all ``t >= tau``. Footstep feasibility does not depend on the DCM, so the
two are capturable together: the push window is simply part of ``first_dt`` (the time
from push start to the next touchdown). ``kappa -> b/m`` for ``tau -> 0`` (an impulse
changes the CoM velocity by J/m, the DCM by bJ/m).

Bound (C6)
----------
With the nominal DCM at push start ``xi_rel`` (relative to the stance-foot centre), the
capture region ``K_N`` (``first_dt = T_SS - t_push``) and ``u(theta) = (cos, sin)``
(``theta = 0``: +x forward, 90 deg: +y left) ::

    J_max(theta) = max{J >= 0 : xi_rel + kappa J u(theta) in K_N}

(exit of a ray from a convex polygon; 0 if ``xi_rel`` is already outside).

Caveats. The bound is exact for this model only: instantaneous steps at exactly these
times, new feet parallel to the stance foot, CoP anywhere in the real foot, point-mass
LIP (no angular momentum, no CoM height change). A double support in which the CoP may
lie in the hull of both feet has the same effect, by (C2), as an instantaneous switch
at some time inside the DS window; that timing freedom is not covered by a fixed
schedule, and step timing is not optimised (by (C4), earlier steps enlarge the region
where ``h_R > 0``, i.e. forward, backward and toward the swing side, and shrink it
toward the stance side).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon
from ._validate import check_finite, check_nonnegative, check_positive, check_shape
from .push import StepLimits

# --- push ------------------------------------------------------------------------------


def push_dcm_gain(b, mass, duration):
    """kappa = b^2/(m tau) (1 - e^{-tau/b}) [m/(N s)], eq. (C5).

    The push-start DCM shift equivalent to a constant-force push of impulse J over
    ``duration`` tau is ``kappa J``. Written with ``expm1`` so that tau -> 0 gives b/m.
    b [s], mass [kg], duration [s]; scalars or broadcastable arrays.
    """
    b, mass, duration = jnp.asarray(b), jnp.asarray(mass), jnp.asarray(duration)
    return -(b * b) / (mass * duration) * jnp.expm1(-duration / b)


# --- regions ---------------------------------------------------------------------------


def reachable_region(limits: StepLimits, side):
    """Reachable footstep region R_side (4, 2), CCW, in the stance-foot frame [m].

    side = +1: the next foot goes to the left of the stance foot (y > 0); -1: right.
    x in [-max_dx, max_dx], side*y in [lat_lo, lat_hi] with the bounds of
    :func:`dcmjax.limit_footstep` (see the module docstring).
    """
    side = jnp.asarray(side)
    lat_lo = jnp.maximum(limits.min_width, limits.nominal_width - limits.max_dy)
    lat_hi = jnp.maximum(limits.nominal_width + limits.max_dy, lat_lo)
    y_lo = jnp.where(side > 0, lat_lo, -lat_hi)
    y_hi = jnp.where(side > 0, lat_hi, -lat_lo)
    dx = jnp.asarray(limits.max_dx)
    return jnp.stack(
        [jnp.stack([-dx, y_lo]), jnp.stack([dx, y_lo]), jnp.stack([dx, y_hi]), jnp.stack([-dx, y_hi])]
    )


def _minkowski_sum_scaled(foot, regions, coef):
    """F (+) sum_j coef_j R_j for convex CCW polygons, (nF + N n_R, 2), CCW.

    foot: (nF, 2); regions: (N, n_R, 2); coef: (N,) >= 0.
    The algorithm of :func:`polygon.minkowski_sum` (all edges merged by polar angle) for
    all summands at once, made robust for the polygons used here (parallel edges, and
    zero-length ones where coef_j = 0):

    * edges shorter than ``1e3 eps`` times the longest one count as zero and sort last
      (under ``jit`` "zero" edges can come out as rounding residues of arbitrary
      direction, e.g. from fused multiply-adds);
    * the result is anchored by its bounding box, which is known exactly
      (min x of A (+) B = min x of A + min x of B, same for y), not by the vertices where
      the smallest-angle edges start (rounding can put one of several parallel edges at
      angle 2 pi - eps and the others at 0, which moves that start vertex by an edge);
    * vertices within rounding of the first one (those after the zero edges) are
      snapped onto it, so the closing edge is exactly zero.
    """
    e_r = coef[:, None, None] * (jnp.roll(regions, -1, axis=1) - regions)
    e = jnp.concatenate([polygon.edges(foot), e_r.reshape(-1, 2)])
    lo = jnp.min(foot, axis=0) + jnp.sum(coef[:, None] * jnp.min(regions, axis=1), axis=0)
    return _merge_edges(e, lo)


def _merge_edges(e, lo):
    """Convex polygon from its edges (any order) and the min corner of its bounding box."""
    ee = jnp.sum(e * e, axis=-1)
    eps = jnp.finfo(e.dtype).eps
    zero = jax.lax.stop_gradient(ee <= (1e3 * eps) ** 2 * jnp.max(ee))
    ang = jnp.mod(jnp.arctan2(e[:, 1], e[:, 0]), 2.0 * np.pi)
    ang = jax.lax.stop_gradient(jnp.where(zero, 4.0 * np.pi, ang))
    steps = jnp.where(zero[:, None], 0.0, e)[jnp.argsort(ang)]
    q = jnp.concatenate([jnp.zeros((1, 2), e.dtype), jnp.cumsum(steps[:-1], axis=0)])
    q = q + (lo - jnp.min(q, axis=0))
    scale = jax.lax.stop_gradient(jnp.max(jnp.abs(q - q[0])))
    near = jax.lax.stop_gradient(jnp.max(jnp.abs(q - q[0]), axis=-1) <= 1e3 * eps * scale)
    return jnp.where(near[:, None], q[0], q)


def _msum2(a, b):
    """A (+) B (Na + Nb, 2) with the same safeguards (for the literal recursion)."""
    e = jnp.concatenate([polygon.edges(a), polygon.edges(b)])
    return _merge_edges(e, jnp.min(a, axis=0) + jnp.min(b, axis=0))


def _as_float(x):
    return jnp.asarray(x, dtype=jnp.result_type(float))


def _canonical(foot_vertices, limits, stance_side, first_dt, step_dt, b, yaw):
    """Same dtypes/weak types whatever the caller passes, so the jit cache is shared."""
    lim = StepLimits(*(_as_float(v) for v in limits))
    return tuple(_as_float(x) for x in (foot_vertices,)) + (lim,) + tuple(
        _as_float(x) for x in (stance_side, first_dt, step_dt, b, yaw)
    )


def _step_regions(limits, stance_side, n_steps):
    """R_j, j = 1..N, (N, 4, 2): step j goes to side -stance_side (-1)^(j-1)."""
    sides = -stance_side * (-1.0) ** jnp.arange(n_steps)
    return jax.vmap(lambda s: reachable_region(limits, s))(sides)


def _regions_closed_form(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw):
    """(N+1, M, 2), M = nF + 4N: K_k = F (+) sum_{j <= k} c_j R_j of (C4), k = 0..N."""
    foot = jnp.asarray(foot_vertices)
    if n_steps == 0:
        return polygon.rotate(foot, yaw)[None]
    r = _step_regions(limits, stance_side, n_steps)
    coef = jnp.exp(-first_dt / b) * jnp.exp(-step_dt / b) ** jnp.arange(n_steps)  # c_j

    def k_region(k):
        c_k = jnp.where(jnp.arange(n_steps) < k, coef, 0.0)
        return polygon.rotate(_minkowski_sum_scaled(foot, r, c_k), yaw)

    return jax.vmap(k_region)(jnp.arange(n_steps + 1))


@functools.partial(jax.jit, static_argnames=("n_steps",))
def _capture_regions_jit(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw):
    return _regions_closed_form(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw)


@functools.partial(jax.jit, static_argnames=("n_steps",))
def _capture_region_jit(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw):
    foot = jnp.asarray(foot_vertices)
    if n_steps == 0:
        return polygon.rotate(foot, yaw)
    r = _step_regions(limits, stance_side, n_steps)
    coef = jnp.exp(-first_dt / b) * jnp.exp(-step_dt / b) ** jnp.arange(n_steps)
    return polygon.rotate(_minkowski_sum_scaled(foot, r, coef), yaw)


def _check_region_args(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw):
    check_shape("foot_vertices", foot_vertices, (None, 2))
    check_finite("foot_vertices", foot_vertices)
    if not isinstance(limits, StepLimits):
        raise ValueError(f"limits: expected a dcmjax.StepLimits, got {type(limits).__name__}")
    limits.validate()
    for name, x in (("stance_side", stance_side), ("first_dt", first_dt), ("step_dt", step_dt), ("b", b), ("yaw", yaw)):
        check_shape(name, x, ())
        check_finite(name, x)
    check_positive("b", b)
    check_positive("step_dt", step_dt)
    check_nonnegative("first_dt", first_dt)
    if not isinstance(n_steps, (int, np.integer)) or isinstance(n_steps, bool) or n_steps < 0:
        raise ValueError(f"n_steps: expected a static int >= 0, got {n_steps!r}")


def capture_region(foot_vertices, limits: StepLimits, stance_side, first_dt, step_dt, b, n_steps: int, yaw=0.0):
    """N-step capture region K_N of eq. (C3), polygon (M, 2), CCW [m], M = nF + 4N.

    foot_vertices: (nF, 2) real foot polygon F, CCW, in the foot frame (centre = origin).
    limits: :class:`dcmjax.StepLimits` (traced leaves).
    stance_side: +1 if the stance foot is the LEFT foot (next foot to the right, R_-1),
        -1 if it is the right foot (next foot to the left, R_+1). Sides then alternate.
    first_dt: time to the first touchdown [s] (outermost level, >= 0); step_dt: time
        between further touchdowns [s] (inner levels, > 0); b: LIP time constant [s].
    n_steps: N, static int >= 0. ``n_steps = 0`` returns F itself.
    yaw: stance-foot yaw [rad]; the region (built in the foot frame, new feet parallel
        to the stance foot) is rotated by it, so it is expressed in world-aligned axes
        centred on the stance foot, like ``xi - p_stance``.

    Evaluated through the closed form (C4) of the recursion (C3) -- one Minkowski sum of
    F and the N scaled step regions, so the vertex count grows by 4 per step, not by
    4 + nF, and compile time does not grow with nested sums; the literal recursion is
    :func:`capture_region_recursive` (same set; the tests compare them). Many vertices
    repeat (parallel edges), as allowed. Exact for the LIP model of the module
    docstring; see "Nesting" there. Differentiable in all float arguments; under your
    own jit/vmap/grad, :func:`capture_regions_raw` skips the Python-side checks.
    """
    _check_region_args(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw)
    args = _canonical(foot_vertices, limits, stance_side, first_dt, step_dt, b, yaw)
    return _capture_region_jit(*args[:6], int(n_steps), args[6])


def capture_regions(foot_vertices, limits: StepLimits, stance_side, first_dt, step_dt, b, n_steps: int, yaw=0.0):
    """K_0, ..., K_N of :func:`capture_region`, stacked (N+1, nF + 4N, 2) (K_k padded by
    zero-length edges). Their union is Koolen's "N or fewer steps" region on this step
    schedule (see :func:`max_push_bound_union`).
    """
    _check_region_args(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw)
    args = _canonical(foot_vertices, limits, stance_side, first_dt, step_dt, b, yaw)
    return _capture_regions_jit(*args[:6], int(n_steps), args[6])


def capture_regions_raw(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps: int, yaw=0.0):
    """:func:`capture_regions` without input checks (for use under jit/vmap/grad)."""
    return _capture_regions_jit(foot_vertices, limits, stance_side, first_dt, step_dt, b, int(n_steps), yaw)


def capture_region_recursive(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps: int, yaw=0.0):
    """K_N by the literal recursion (C3), from the inside out, (nF + N (4 + nF), 2).

    K_0 = F; level l = 1..N has stance side sigma (-1)^(N-l), steps with R_{-sigma_l} and
    uses a = e^{-step_dt/b}, except the outermost (l = N): a_1 = e^{-first_dt/b}. Each
    level is ``a (R (+) K) (+) (1 - a) F``, padded to a fixed vertex count (zero-length
    edges) so that the levels run in a ``lax.scan``. Same set as :func:`capture_region`;
    kept as the reference implementation of (C3). No input checks; jit-able.
    """
    return _capture_region_recursive_jit(foot_vertices, limits, stance_side, first_dt, step_dt, b, int(n_steps), yaw)


@functools.partial(jax.jit, static_argnames=("n_steps",))
def _capture_region_recursive_jit(foot_vertices, limits, stance_side, first_dt, step_dt, b, n_steps, yaw):
    foot = jnp.asarray(foot_vertices)
    nf = foot.shape[0]
    m = nf + n_steps * (4 + nf)
    if n_steps == 0:
        return polygon.rotate(foot, yaw)
    pad = jnp.concatenate([foot, jnp.broadcast_to(foot[:1], (m - nf, 2))])

    def level(a, step_region, inner):
        # the zero-length (padding) edges of ``inner`` sort last, so the 4 + nF trailing
        # vertices dropped coincide with the first one
        return _msum2(a * _msum2(step_region, inner), (1.0 - a) * foot)[:m]

    sigma = jnp.asarray(stance_side)

    def body(inner, ell):  # inner levels ell = 1 .. N-1
        side = sigma * (-1.0) ** (n_steps - ell)  # stance side of this level
        return level(jnp.exp(-step_dt / b), reachable_region(limits, -side), inner), None

    inner, _ = jax.lax.scan(body, pad, jnp.arange(1, n_steps))
    return polygon.rotate(level(jnp.exp(-first_dt / b), reachable_region(limits, -sigma), inner), yaw)


# the ray geometry (the push bound along a direction) lives in capture_rays.py
from .capture_rays import (max_push_bound, max_push_bound_union, ray_exit, ray_interval,  # noqa: E402,F401
                           unit_directions)

_MOVED = ('PaperBound', 'paper_setting', 'paper_bound', 'sweep_bound', 'support_directions', 'capture_supports_timing', 'max_push_bound_halfspaces', 'timing_dt_ranges', 'sweep_bound_timing')


def __getattr__(name):
    if name in _MOVED:
        from . import capture_sweep

        return getattr(capture_sweep, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
