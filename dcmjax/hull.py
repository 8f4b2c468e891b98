"""Projection onto the convex hull of a few points, without ordering the hull.

:func:`dcmjax.polygon.hull_of_points` orders the hull by gift wrapping: M - 1 steps, each an
``argmin`` over the points that waits for the one before. In a simulation tick (the LIP's
support polygon of two feet, 8 corners) that chain of small reductions dominated the tick on a
CPU. Here every directed pair (i, j) of points is tested at once: it lies on the hull's
boundary, traversed counter-clockwise, iff P_j != P_i and no point lies to its right. The
projection of a point is then its nearest point over those segments, and the point is inside
iff it lies left of (or on) every one of them. Collinear points on the boundary give
overlapping segments, all on the boundary, so the result is the same; a hull of zero area
(all points on one line) has no inside, as in :mod:`dcmjax.polygon`.

For one point set; batch with ``jax.vmap``. Differentiable in the points and the point
(the set of boundary pairs is piecewise constant).
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from .polygon import edge_parameter


class HullEdges(NamedTuple):
    """The boundary pairs of conv(points) for M points: ``start`` / ``edge`` (M*M, 2) the
    pair's start P_i and P_j - P_i, ``on_hull`` (M*M,) bool, ``solid`` whether the hull
    has a positive area."""

    start: jnp.ndarray
    edge: jnp.ndarray
    on_hull: jnp.ndarray
    solid: jnp.ndarray


def hull_edges(points) -> HullEdges:
    """:class:`HullEdges` of ``points`` (M, 2). A point within ``64 eps`` (relative to the
    largest squared distance) of a pair's line counts as on it, so rounding never drops a
    boundary pair of collinear points."""
    m = points.shape[0]
    d = points[None, :, :] - points[:, None, :]  # d[i, j] = P_j - P_i
    # cross(P_j - P_i, P_k - P_i) for every pair (i, j) and point k: (M, M, M)
    cross = d[:, :, None, 0] * d[:, None, :, 1] - d[:, :, None, 1] * d[:, None, :, 0]
    ee = jnp.sum(d * d, axis=-1)
    scale = jax.lax.stop_gradient(jnp.max(ee))
    tol = 64.0 * jnp.finfo(points.dtype).eps * scale
    long = ee > tol * 64.0 * jnp.finfo(points.dtype).eps  # |e| > 64 eps of the largest distance
    on_hull = jax.lax.stop_gradient(long & jnp.all(cross >= -tol, axis=-1))
    solid = jax.lax.stop_gradient(jnp.any(on_hull & jnp.any(cross > tol, axis=-1)))
    start = jnp.broadcast_to(points[:, None, :], (m, m, 2)).reshape(m * m, 2)
    return HullEdges(start, d.reshape(m * m, 2), on_hull.reshape(m * m), solid)


def project_on_hull(edges: HullEdges, point):
    """Euclidean projection of ``point`` (2,) onto the hull of :func:`hull_edges`:
    ``(projection (2,), inside bool)``, as ``polygon.project(hull_of_points(points), point)``
    gives it (a point inside returns itself)."""
    ex, ey = edges.edge[:, 0], edges.edge[:, 1]
    dx, dy = point[0] - edges.start[:, 0], point[1] - edges.start[:, 1]
    t, _ = edge_parameter(ex, ey, dx, dy)
    qx, qy = edges.start[:, 0] + t * ex, edges.start[:, 1] + t * ey
    d2 = jnp.where(edges.on_hull, (point[0] - qx) ** 2 + (point[1] - qy) ** 2, jnp.inf)
    k = jnp.argmin(d2)
    inside = jnp.all(jnp.where(edges.on_hull, ex * dy - ey * dx >= 0, True)) & edges.solid
    return jnp.where(inside, point, jnp.stack([qx[k], qy[k]])), inside
