"""Ray geometry of the capturability bound (:mod:`dcmjax.capture`): where a ray from the DCM
leaves a capture region, and the largest push along each direction that keeps the DCM inside
(the region's support along the push, scaled by the push's DCM gain)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from . import polygon


def _ray_terms(poly, origin, direction):
    """Per edge: s_k = cross(e_k, o - v_k) (>= 0 inside), r_k = cross(e_k, d), and a mask
    of edges that are not (rounding-)degenerate."""
    e = polygon.edges(poly)
    ee = jnp.sum(e * e, axis=-1)
    thr = (1e3 * jnp.finfo(poly.dtype).eps) ** 2 * jnp.max(ee)
    sig = jax.lax.stop_gradient(ee > thr)
    rel = origin - poly
    s = e[:, 0] * rel[:, 1] - e[:, 1] * rel[:, 0]
    r = e[:, 0] * direction[1] - e[:, 1] * direction[0]
    return s, r, sig


@jax.jit
def ray_interval(polygon_vertices, origin, direction):
    """Parameter interval {t >= 0 : origin + t direction in P} of a convex CCW polygon.

    Returns ``(t_in, t_out, hit)``: scalars, ``hit`` False when the ray misses (then
    t_in, t_out are meaningless but finite). t is in units of ``|direction|``; an
    unbounded interval (``direction = 0`` inside) gives ``t_out = inf``. NaN-free
    gradients (masked divisions, no norms).
    """
    poly = jnp.asarray(polygon_vertices)
    origin, direction = jnp.asarray(origin), jnp.asarray(direction)
    s, r, sig = _ray_terms(poly, origin, direction)
    leave = sig & (r < 0)  # s + t r >= 0  <=>  t <= s / (-r)
    enter = sig & (r > 0)  # t >= -s / r
    t_up = jnp.where(leave, s / jnp.where(leave, -r, 1.0), jnp.inf)
    t_lo = jnp.where(enter, -s / jnp.where(enter, r, 1.0), -jnp.inf)
    t_out = jnp.min(t_up)
    t_in = jnp.maximum(jnp.max(t_lo), 0.0)
    parallel_ok = jnp.all(jnp.where(sig & (r == 0), s >= 0, True))
    hit = parallel_ok & (t_in <= t_out) & (polygon.area(poly) > 0)
    t_out = jnp.where(hit, t_out, 0.0)
    t_in = jnp.where(hit, t_in, 0.0)
    return t_in, t_out, hit


@jax.jit
def ray_exit(polygon_vertices, origin, direction):
    """Distance t >= 0 along ``origin + t direction`` to the boundary of a convex CCW
    polygon (N, 2), for ``origin`` (2,) inside; 0 if ``origin`` is outside (or the
    polygon has no area). t is in units of ``|direction|``. Gradient-safe (no NaN).
    """
    poly = jnp.asarray(polygon_vertices)
    origin, direction = jnp.asarray(origin), jnp.asarray(direction)
    s, r, sig = _ray_terms(poly, origin, direction)
    inside = jnp.all(jnp.where(sig, s >= 0, True)) & (polygon.area(poly) > 0)
    leave = sig & (r < 0)
    t_up = jnp.where(leave, s / jnp.where(leave, -r, 1.0), jnp.inf)
    return jnp.where(inside, jnp.maximum(jnp.min(t_up), 0.0), 0.0)


def unit_directions(directions_rad):
    """u(theta) = (cos theta, sin theta), (D, 2); theta = 0 forward (+x), pi/2 left."""
    th = jnp.asarray(directions_rad)
    return jnp.stack([jnp.cos(th), jnp.sin(th)], axis=-1)


@jax.jit
def max_push_bound(xi_rel, region, kappa, directions_rad):
    """J_max(theta) of eq. (C6) [N s], (D,).

    xi_rel: (2,) nominal DCM at push start minus the stance-foot centre [m], same axes
        as ``region``; region: (M, 2) capture region K_N; kappa: push_dcm_gain [m/(N s)],
        > 0; directions_rad: (D,) push directions [rad].
    The ray parameter of ``xi_rel + t kappa u`` is the impulse itself.
    """
    xi_rel, region, kappa = jnp.asarray(xi_rel), jnp.asarray(region), jnp.asarray(kappa)
    return jax.vmap(lambda u: ray_exit(region, xi_rel, kappa * u))(unit_directions(directions_rad))


@jax.jit
def max_push_bound_union(xi_rel, regions, kappa, directions_rad):
    """J_max(theta) [N s], (D,), for the union of convex regions ``regions`` (K, M, 2)
    (e.g. :func:`capture_regions`: "N or fewer steps"): the end of the connected part
    of {J >= 0 : xi_rel + kappa J u in K_0 u ... u K_N} that contains J = 0 (0 if
    xi_rel lies in none of them). Other arguments as in :func:`max_push_bound`."""
    xi_rel, kappa, regions = jnp.asarray(xi_rel), jnp.asarray(kappa), jnp.asarray(regions)
    n_regions = regions.shape[0]

    def one(u):
        t_in, t_out, hit = jax.vmap(lambda p: ray_interval(p, xi_rel, kappa * u))(regions)
        reach = jnp.zeros((), t_out.dtype)
        reached = jnp.zeros((), bool)
        for _ in range(n_regions):  # each pass chains at least one more interval, if any
            ok = hit & (t_in <= reach)
            reached = reached | jnp.any(ok)
            reach = jnp.maximum(reach, jnp.max(jnp.where(ok, t_out, 0.0)))
        return jnp.where(reached, reach, 0.0)

    return jax.vmap(one)(unit_directions(directions_rad))


# moved to :mod:`dcmjax.capture_sweep` (one job a module); still reachable from here
