"""Projection onto the ankle set for a foot known when the program is built (issue 13).

The ankle set of eqs. (15) and (20) is a Minkowski sum A (+) B of two copies of one convex
foot polygon F: A = c_cur R(yaw_cur) F and B = c_next R(yaw_next) F. :mod:`dcmjax.polygon`
builds it for any (traced) foot by ranking the merged edges by angle, 64 comparisons for a
rectangle, and projects onto the result. With F a constant the merge depends on one
number: the relative yaw delta = yaw_next - yaw_cur (mod 2 pi). Its order changes only
where an edge of B turns parallel to an edge of A, at the angles nu_k - nu_m between F's
edge normals, so it is tabulated here once per interval of delta:

- every edge of A (+) B is an edge of A moved by a vertex of B, or the reverse, and the
  tables give, for each of the 2N edges ("lanes") and each interval, the vertex of F in A
  (``p_vertex``) and in B (``q_vertex``) whose sum starts the edge. Where two edges are
  parallel (delta on a breakpoint, e.g. both feet at the same yaw), A's edge comes first,
  for every lane alike, so the lanes always tile the boundary;
- a point is inside the sum iff it lies inside every lane's half-plane; outside, its
  projection is the nearest point over the lanes' segments.

All lanes are computed as one vector and then walked in one pass (the nearest point and
the inside test together) as a chain of ``where``: XLA:CPU runs a reduction op at about
2 us even over 8 lanes, and a chain of scalar kernels in a fraction of that. Same results as ``polygon.project_xy`` on ``polygon.minkowski_sum_xy``
up to rounding; work is done in A's frame.
"""

from __future__ import annotations

import functools
import operator
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon

_TWO_PI = 2.0 * np.pi


class SumTables(NamedTuple):
    """Constants of A (+) B for one foot F of N edges (NumPy, float64).

    breaks: (R,) interval starts of delta in [0, 2 pi), breaks[0] = 0.
    p_vertex, q_vertex: (R, 2N, 2) the vertex of F taken in A and in B by each lane.
    edge: (2N, 2) the lane's edge of F (lanes 0..N-1: A's edges, N..2N-1: B's).
    edge_sq: (2N,) its squared length.
    """

    breaks: np.ndarray
    p_vertex: np.ndarray
    q_vertex: np.ndarray
    edge: np.ndarray
    edge_sq: np.ndarray

    @property
    def n_edges(self) -> int:
        return self.edge.shape[0] // 2


class SumFrame(NamedTuple):
    """The per-solve scalars of A (+) B: the scales (made >= 0), cos / sin of A's yaw and
    of delta, and delta's interval index (float, an exact integer)."""

    c_cur: jnp.ndarray
    c_next: jnp.ndarray
    cos_cur: jnp.ndarray
    sin_cur: jnp.ndarray
    cos_rel: jnp.ndarray
    sin_rel: jnp.ndarray
    interval: jnp.ndarray


def sum_tables(vertices) -> SumTables:
    """Tables for the foot ``vertices`` (N, 2), convex and CCW (repeated vertices dropped)."""
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    v = v[np.hypot(e[:, 0], e[:, 1]) > 1e-12 * np.max(np.abs(v))]
    e = np.roll(v, -1, axis=0) - v
    nu = np.mod(np.arctan2(-e[:, 0], e[:, 1]), _TWO_PI)  # outward normals (e_y, -e_x)
    first = int(np.argmin(nu))  # A's walk starts at the vertex before its smallest normal
    v, e, nu = np.roll(v, -first, 0), np.roll(e, -first, 0), np.roll(nu, -first)
    n = len(v)
    if n < 3 or np.any(np.diff(nu) <= 0):
        raise ValueError("foot.vertices: expected a convex polygon in counter-clockwise order")
    breaks = np.sort(np.mod(nu[:, None] - nu[None, :], _TWO_PI).ravel())
    breaks = breaks[np.append(True, np.diff(breaks) > 1e-9) & (breaks < _TWO_PI - 1e-9)]  # 0 first
    mids = 0.5 * (breaks + np.append(breaks[1:], _TWO_PI))
    p_vertex = np.zeros((len(breaks), 2 * n, 2))
    q_vertex = np.zeros((len(breaks), 2 * n, 2))
    for r, delta in enumerate(mids):
        beta = np.mod(nu + delta, _TWO_PI)  # B's normals in A's frame
        start_b = int(np.argmin(beta))
        for k in range(n):  # A's edge k: after the B edges of smaller angle
            p_vertex[r, k], q_vertex[r, k] = v[k], v[(start_b + int(np.sum(beta < nu[k]))) % n]
        for m in range(n):  # B's edge m: after the A edges of smaller or equal angle
            p_vertex[r, n + m], q_vertex[r, n + m] = v[int(np.sum(nu <= beta[m])) % n], v[m]
    edge = np.concatenate([e, e])
    return SumTables(breaks, p_vertex, q_vertex, edge, np.sum(edge * edge, axis=1))


def sum_frame(tables: SumTables, c_cur, c_next, yaw_cur, yaw_next) -> SumFrame:
    """The scalars of :class:`SumFrame` from the scales and yaws of A and B [rad]. A
    negative scale is a half turn (a convex polygon's point reflection)."""
    dt = jnp.result_type(c_cur, c_next, yaw_cur, yaw_next, 0.0)  # a float type, ints promoted
    yaw_cur = yaw_cur + jnp.where(c_cur < 0, np.pi, 0.0)
    yaw_next = yaw_next + jnp.where(c_next < 0, np.pi, 0.0)
    rel = yaw_next - yaw_cur
    rel = rel - _TWO_PI * jnp.floor(rel * (1.0 / _TWO_PI))  # in [0, 2 pi] (2 pi: the last interval)
    interval = sum((rel >= jnp.asarray(b, dt)).astype(dt) for b in tables.breaks[1:])
    # the four as one cos of one vector: one kernel that every consumer reads (XLA:CPU
    # materialises each transcendental that several kernels share)
    cos_cur, cos_rel, sin_cur, sin_rel = jnp.cos(jnp.stack([yaw_cur, rel, yaw_cur - 0.5 * np.pi, rel - 0.5 * np.pi]))
    return SumFrame(jnp.abs(c_cur).astype(dt), jnp.abs(c_next).astype(dt), cos_cur, sin_cur, cos_rel, sin_rel,
                    jnp.asarray(interval, dt))


def _nearest_reduce(d2, qx, qy, outside):
    # a chain of where over the lanes, not lax.reduce: XLA:CPU runs a reduction, even a
    # fused one over 8 lanes, at about 2 us, where the chain's scalar kernels cost a few
    # tenths each (issue 13: the fast solve 23.8 -> 18.4 us against a 14.2 us floor).
    # From +inf, as a reduction would start: a lane whose d2 is NaN (a scale so small that
    # its squared edge underflows) is never taken.
    zero = jnp.zeros((), qx.dtype)
    bx, by = polygon.at_first_min(d2, qx, qy, start=(jnp.asarray(jnp.inf, d2.dtype), zero, zero))
    return bx, by, functools.reduce(operator.or_, [outside[k] for k in range(outside.shape[0])])


@jax.custom_jvp
def nearest_on_lanes(d2, qx, qy, outside):
    """``(qx[k], qy[k], any(outside))`` for k the first lane of the smallest ``d2`` (each
    (L,), L >= 1), as one pass over the lanes without a reduction op (see
    ``_nearest_reduce``). Differentiable in ``qx``, ``qy`` (the lane is piecewise
    constant)."""
    return _nearest_reduce(d2, qx, qy, outside)


@nearest_on_lanes.defjvp
def _nearest_on_lanes_jvp(primals, tangents):
    d2, qx, qy, outside = primals
    out = _nearest_reduce(d2, qx, qy, outside)
    pick = jnp.arange(d2.shape[0]) == jnp.argmin(d2)
    tx, ty = (jnp.sum(jnp.where(pick, jnp.asarray(tan, q.dtype), 0)) for tan, q in zip(tangents[1:3], (qx, qy)))
    return out, (tx, ty, np.zeros((), dtype=jax.dtypes.float0))


def project_in_frame(tables: SumTables, frame: SumFrame, px, py):
    """Euclidean projection of (px, py) (world, relative to the sum's origin) onto
    A (+) B: ``(x, y, inside)``; a point inside returns itself, a sum of zero area has no
    inside."""
    f = frame
    dt = f.c_cur.dtype
    n = tables.n_edges
    is_a = np.arange(2 * n) < n
    ux, uy = f.cos_cur * px + f.sin_cur * py, f.cos_cur * py - f.sin_cur * px  # into A's frame
    r = f.interval.astype(jnp.int32)
    p_v, q_v = jnp.asarray(tables.p_vertex, dt)[r], jnp.asarray(tables.q_vertex, dt)[r]
    ncos, nsin = f.c_next * f.cos_rel, f.c_next * f.sin_rel  # B = c_next R(delta) F in A's frame
    sx = f.c_cur * p_v[:, 0] + (ncos * q_v[:, 0] - nsin * q_v[:, 1])
    sy = f.c_cur * p_v[:, 1] + (nsin * q_v[:, 0] + ncos * q_v[:, 1])
    e0x, e0y = jnp.asarray(tables.edge[:, 0], dt), jnp.asarray(tables.edge[:, 1], dt)
    ex = jnp.where(is_a, f.c_cur * e0x, ncos * e0x - nsin * e0y)
    ey = jnp.where(is_a, f.c_cur * e0y, nsin * e0x + ncos * e0y)
    c_own = jnp.where(is_a, f.c_cur, f.c_next)
    ee = c_own * c_own * jnp.asarray(tables.edge_sq, dt)
    dx, dy = ux - sx, uy - sy
    de = dx * ex + dy * ey
    big = jnp.maximum(f.c_cur, f.c_next)
    # a lane of a polygon scaled to (near) a point is its vertex: no division by its length
    nondeg = c_own > 64.0 * jnp.finfo(dt).eps * big
    t = jnp.where(nondeg, jnp.clip(de, 0.0, ee) / jnp.where(nondeg, ee, 1.0), 0.0)
    qx, qy = sx + t * ex, sy + t * ey
    qx, qy, outside = nearest_on_lanes((ux - qx) ** 2 + (uy - qy) ** 2, qx, qy, ex * dy - ey * dx < 0)
    inside = ~outside & (big > 0)
    wx, wy = f.cos_cur * qx - f.sin_cur * qy, f.sin_cur * qx + f.cos_cur * qy  # back to the world
    return jnp.where(inside, px, wx), jnp.where(inside, py, wy), inside


def project_on_sum(tables: SumTables, c_cur, c_next, yaw_cur, yaw_next, px, py):
    """Projection of (px, py) onto c_cur R(yaw_cur) F (+) c_next R(yaw_next) F, F the
    foot of ``tables``: ``(x, y, inside)`` as ``polygon.project_xy`` gives it."""
    return project_in_frame(tables, sum_frame(tables, c_cur, c_next, yaw_cur, yaw_next), px, py)
