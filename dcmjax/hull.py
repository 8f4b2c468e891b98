"""Projection onto the convex hull of a point set without building the hull.

The support polygon of two feet is the convex hull of their corners. Gift wrapping it
(:func:`dcmjax.polygon.hull_of_points`) is M - 1 wrap steps one after another, each an
argmin over all M points, every control tick; here the projection is the nearest point over
all M (M - 1) / 2 segments between the points instead, a few wide elementwise operations
and one chain of selects. On this project's 2-core CPU, run by run in alternation, a LIP
Fig. 5 sweep's later calls ran 1.7-2.1x faster with it, with the same cells (2026-12-24,
``docs/cpu/lip_hull_2026-12-24.txt``). The walking MJX controller keeps the gift wrapping: with this projection its cold
Fig. 5 sweep on one H100 compiled for 15.6 / 15.8 s against 13.8 s in the same call
(``docs/gpu/h100_2026-12-24_k/``), and its rollouts ran no faster. For one point set; batch
with ``jax.vmap``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from . import polygon


class PointPairs(NamedTuple):
    """Every pair i < j of M points (M >= 2) as a segment, in coordinates relative to the
    first point (``origin``): starts ``ax, ay`` and vectors ``ex, ey`` (each (M (M - 1) / 2,)),
    the points ``x, y`` (M,), ``spread``: the longest pair's length (stop-gradient). What
    :func:`project_on_pairs` needs, made once for several projections onto one hull
    (:func:`point_pairs`)."""

    origin: tuple
    x: jnp.ndarray
    y: jnp.ndarray
    ax: jnp.ndarray
    ay: jnp.ndarray
    ex: jnp.ndarray
    ey: jnp.ndarray
    spread: jnp.ndarray


def point_pairs(points) -> PointPairs:
    """:class:`PointPairs` of ``points`` (M, 2), built from static slices (no gather)."""
    m = points.shape[0]
    if m < 2:
        raise ValueError(f"points: need at least 2 points, got shape {points.shape}")
    ox, oy = points[0, 0], points[0, 1]  # local coordinates: the rounding scales with the spread
    x, y = points[:, 0] - ox, points[:, 1] - oy
    ax = jnp.concatenate([jnp.broadcast_to(x[i], (m - 1 - i,)) for i in range(m - 1)])
    ay = jnp.concatenate([jnp.broadcast_to(y[i], (m - 1 - i,)) for i in range(m - 1)])
    ex = jnp.concatenate([x[i + 1:] for i in range(m - 1)]) - ax
    ey = jnp.concatenate([y[i + 1:] for i in range(m - 1)]) - ay
    spread = jax.lax.stop_gradient(jnp.sqrt(jnp.max(ex * ex + ey * ey)))
    return PointPairs((ox, oy), x, y, ax, ay, ex, ey, spread)


def project_on_pairs(pairs: PointPairs, point):
    """Euclidean projection of ``point`` (2,) onto the convex hull of the points of
    ``pairs``: ``(projection (2,), inside bool)``; see :func:`project_points`.

    Outside iff the nearest segment point q meets the projection's optimality condition
    <s - q, p - q> <= 0 for every point s (then for all of the hull). Its tolerance covers
    q's rounding (about eps L, L the spread) times |s - q| <= L, and the products'. Inside,
    the points on p's side of q's segment give <s - q, p - q> of about W |p - q| (W: their
    largest distance from the segment's line), so a point is taken for outside, and returned
    on the segment, only within 8 eps L^2 / W of it: on a hull of some width that is a
    rounding error; on a sliver (W small) the error is below min(W, 8 eps L^2 / W) <=
    sqrt(8 eps) L (float32: 1e-3 L, reached only on a sliver about that wide, as two feet in
    tandem offset sideways by a fraction of a millimetre make)."""
    x, y, ax, ay, ex, ey = pairs.x, pairs.y, pairs.ax, pairs.ay, pairs.ex, pairs.ey
    ox, oy = pairs.origin
    px, py = point[0] - ox, point[1] - oy
    t, _ = polygon.edge_parameter(ex, ey, px - ax, py - ay)
    qx, qy = ax + t * ex, ay + t * ey
    # two values a lane in the chain (each more costs about a fifth of the projection); the
    # nearest distance is derived from them, not carried
    nx, ny = polygon.at_first_min((px - qx) ** 2 + (py - qy) ** 2, qx, qy)
    n2 = (px - nx) ** 2 + (py - ny) ** 2
    dots = (x - nx) * (px - nx) + (y - ny) * (py - ny)
    tol = 8.0 * jnp.finfo(n2.dtype).eps * pairs.spread * (jnp.sqrt(n2) + pairs.spread)
    inside = jax.lax.stop_gradient(jnp.any(dots > tol))
    return jnp.stack([jnp.where(inside, px, nx) + ox, jnp.where(inside, py, ny) + oy]), inside


def project_points(points, point):
    """Euclidean projection of ``point`` (2,) onto the convex hull of ``points`` (M, 2),
    M >= 2, without building the hull: the nearest point over all M (M - 1) / 2 segments
    between the points (each lies in the hull, and a point outside projects onto a hull
    edge, one of them), unless ``point`` is inside (:func:`project_on_pairs` says how that
    is decided, and its bound on slivers). Equals ``polygon.project(polygon.hull_of_points(
    points), point)`` to rounding otherwise (tests/test_hull.py). Returns ``(projection (2,),
    inside bool)``; gradients as :func:`dcmjax.polygon.project`'s (a point inside: the
    identity), finite in float32. Points in any order, repeats allowed; a hull of zero area
    has no inside. Several points onto one hull: :func:`point_pairs` once, then
    :func:`project_on_pairs`."""
    return project_on_pairs(point_pairs(points), point)
