"""Convex polygons with a fixed number of vertices, for ``jit``/``vmap``/``grad``.

A polygon is an array of vertices, shape (N, 2), in counter-clockwise order. Repeated
vertices (zero-length edges) are allowed: they keep the vertex count fixed when a
polygon is scaled to a point or when a Minkowski sum has parallel edges.

The JAX functions here are for one polygon; batch them with ``jax.vmap``. The ``*_np``
helpers run in NumPy at the Python boundary (building foot shapes from user data).
"""

from __future__ import annotations

import functools
import operator

import jax
import jax.numpy as jnp
import numpy as np

_TWO_PI = 2.0 * np.pi


def rectangle(half_length, half_width):
    """Axis-aligned rectangle centred at the origin, (4, 2), CCW. From concrete (Python or
    NumPy) sizes it is built on the host and put on the device (no eager program to compile:
    the library's defaults are made at import)."""
    if all(isinstance(v, (int, float, np.number)) or (isinstance(v, np.ndarray) and v.ndim == 0)
           for v in (half_length, half_width)):
        hl, hw = float(half_length), float(half_width)
        return jax.device_put(np.array([[-hl, -hw], [hl, -hw], [hl, hw], [-hl, hw]]))
    hl = jnp.asarray(half_length)
    hw = jnp.asarray(half_width)
    return jnp.stack(
        [jnp.stack([-hl, -hw]), jnp.stack([hl, -hw]), jnp.stack([hl, hw]), jnp.stack([-hl, hw])]
    )


def rotation(yaw):
    """2-D rotation matrix R(yaw), (2, 2)."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return jnp.array([[c, -s], [s, c]])


def rotate(vertices, yaw):
    """Rotate a polygon about the origin by ``yaw`` [rad]: R (x) V of eq. (13)."""
    x, y = rotate_xy(vertices[:, 0], vertices[:, 1], yaw)
    return jnp.stack([x, y], axis=-1)


def rotate_xy(x, y, yaw):
    """:func:`rotate` on coordinates kept apart, ``(x (N,), y (N,)) -> (x', y')``.

    Elementwise (no matrix product): on the CPU a 2 x 2 ``dot`` is a library call of its
    own, and under ``vmap`` a batch of tiny matrix products."""
    c, s = jnp.cos(yaw), jnp.sin(yaw)
    return x * c - y * s, x * s + y * c


def edges(vertices):
    """Edge vectors e_k = v_{k+1} - v_k, (N, 2)."""
    return jnp.roll(vertices, -1, axis=0) - vertices


def area(vertices):
    """Signed area (positive for CCW), shoelace formula."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * jnp.sum(x * jnp.roll(y, -1) - jnp.roll(x, -1) * y)


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


# --- small static loops ----------------------------------------------------------------
# The polygons here have a few vertices, fixed at trace time. In the Minkowski sum the
# ranks and the vertex choice are written out as elementwise masks, adds and selects on
# static slices: XLA:CPU fuses them into the surrounding loop, where a reduce or a small
# matmul is a kernel (and under vmap a library call per row) of its own. The projection
# keeps its reductions as reduce ops: there they are where XLA stops fusing, which keeps
# it from recomputing the Minkowski sum inside each of the projection's kernels (written
# out, the batched solve was 2-3x slower).


def _roll1(x):
    """``jnp.roll(x, -1)`` of a 1-D array: x[1], ..., x[n-1], x[0]."""
    return jnp.concatenate([x[1:], x[:1]])


def _sum_static(terms):
    """Sum of a Python list of arrays, in list order."""
    return functools.reduce(operator.add, terms)


def at_first_min(key, *values, start=None):
    """``v[argmin(key)]`` for each v in ``values`` (the first minimum, like jnp.argmin),
    by a static chain of selects. ``start``: ``(key0, *values0)`` to begin from instead of
    lane 0 (e.g. ``(inf, 0, ...)``, so that a lane whose key is NaN is never taken)."""
    if start is None:
        best, out, lanes = key[0], [v[0] for v in values], range(1, key.shape[0])
    else:
        best, out, lanes = start[0], list(start[1:]), range(key.shape[0])
    for k in lanes:
        lower = key[k] < best
        best = jnp.where(lower, key[k], best)
        out = [jnp.where(lower, v[k], o) for v, o in zip(values, out)]
    return tuple(out)


def pseudo_angle(x, y):
    """A strictly increasing function of atan2(y, x) mod 2 pi, in [0, 4); 4 at (0, 0).

    Orders directions like the polar angle with one division and no transcendental
    function (only the order is ever used).
    """
    l1 = jnp.abs(x) + jnp.abs(y)
    r = x / jnp.where(l1 > 0, l1, 1.0)
    return jnp.where(l1 > 0, jnp.where(y >= 0, 1.0 - r, 3.0 + r), 4.0)


def minkowski_sum(a, b):
    """Minkowski sum A (+) B of two convex CCW polygons, (Na + Nb, 2), CCW.

    Edges of both polygons are merged by polar angle, starting from the sum of the two
    vertices where each polygon's smallest-angle edge starts. Zero-length edges sort
    last and add nothing, so scaled-to-a-point polygons are fine. Differentiable in the
    vertices (the ordering is piecewise constant).
    """
    x, y = minkowski_sum_xy(a[:, 0], a[:, 1], b[:, 0], b[:, 1])
    return jnp.stack([x, y], axis=-1)


def minkowski_sum_xy(ax, ay, bx, by):
    """:func:`minkowski_sum` on coordinates kept apart: ``(x (Na+Nb,), y (Na+Nb,))``.

    Merge by rank: edge q goes to position rank_q, the number of edges of smaller angle
    (ties: the lower index first, A before B). Vertex p is a_i + b_j, with a_i the A vertex
    reached after the edges at positions below p (the end of the A edge of largest rank
    below p, or A's start vertex if there is none) and b_j likewise: one rounding per
    coordinate, where a running sum of the merged edges rounds up to Na + Nb - 1 times
    (10^6 float32 step adjustments against float64: 99.9th-percentile error of dp 2.4e-6 m
    this way, 2.9e-6 to 4.0e-6 m with running sums). All with masks and selects on static
    slices: no sort, gather, matmul or cumsum.
    """
    na, nb = ax.shape[0], bx.shape[0]
    k = na + nb
    ex = jnp.concatenate([_roll1(ax) - ax, _roll1(bx) - bx])
    ey = jnp.concatenate([_roll1(ay) - ay, _roll1(by) - by])
    # zero-length edges sort last; a repeated vertex of a scaled polygon can come out of an
    # FMA as a residue of ~1 ulp in any direction, which ranked among the real edges broke
    # the merge (jit only): edges that short count as zero length, as in _nearest_xy
    ee = ex * ex + ey * ey
    zero = ee <= (64.0 * jnp.finfo(ee.dtype).eps) ** 2 * jnp.max(ee)
    key = jax.lax.stop_gradient(jnp.where(zero, 8.0, pseudo_angle(ex, ey)))
    sax, say = at_first_min(key[:na], ax, ay)
    sbx, sby = at_first_min(key[na:], bx, by)
    pos = jnp.arange(k)
    rank = _sum_static([((key[j] < key) | ((key[j] == key) & (j < pos))).astype(jnp.int32) for j in range(k)])

    def reached(xs, ys, x0, y0, ranks):
        """Per position p: the end of the edge of largest rank below p, else (x0, y0)."""
        n_v = xs.shape[0]
        cur_x, cur_y = jnp.broadcast_to(x0, (k,)), jnp.broadcast_to(y0, (k,))
        best = jnp.full((k,), -1, jnp.int32)
        for i in range(n_v):
            take = (ranks[i] < pos) & (ranks[i] > best)
            end = (i + 1) % n_v
            cur_x, cur_y = jnp.where(take, xs[end], cur_x), jnp.where(take, ys[end], cur_y)
            best = jnp.where(take, ranks[i], best)
        return cur_x, cur_y

    rax, ray = reached(ax, ay, sax, say, rank[:na])
    rbx, rby = reached(bx, by, sbx, sby, rank[na:])
    start_x, start_y = sax + sbx, say + sby
    # The vertices after the last nonzero edge close the polygon: they must be the start
    # exactly. Built as start + (sum of all edges) they were a rounding residue off it
    # (rotated feet): a spurious edge of ~1 ulp and arbitrary direction back to the start,
    # whose half-plane project() took for a side (points inside came out "outside") and
    # whose 1/|e|^4 gradient term overflowed in float32 (issue 11). Here they are the start
    # up to edges too short to square (taken for zero-length ones); snapped onto it anyway.
    closed = pos >= _sum_static([(key[q] < 8.0).astype(jnp.int32) for q in range(k)])
    return jnp.where(closed, start_x, rax + rbx), jnp.where(closed, start_y, ray + rby)


def _pow2_scale(x):
    """``ldexp(1, frexp(x)[1])`` for finite x >= tiny (the power of two 2^e with
    x = m 2^e, m in [0.5, 1)), else 1: the exponent bits of x, times 2. Exact, and
    elementwise (``jnp.ldexp`` is a pow)."""
    finfo = jnp.finfo(x.dtype)
    if x.dtype == jnp.float64:
        ity, mask = jnp.int64, 0x7FF0000000000000
    elif x.dtype == jnp.float32:
        ity, mask = jnp.int32, 0x7F800000
    else:  # other float types: the generic route
        return jnp.where(x >= finfo.tiny, jnp.ldexp(jnp.ones_like(x), jnp.frexp(x)[1]), 1.0)
    bits = jax.lax.bitcast_convert_type(x, ity) & jnp.asarray(mask, ity)
    p2 = 2.0 * jax.lax.bitcast_convert_type(bits, x.dtype)  # 2^(floor(log2 x) + 1); inf past the range
    return jnp.where((x >= finfo.tiny) & (x <= finfo.max), p2, 1.0)


def edge_parameter(ex, ey, dx, dy):
    """``(t, nondeg)`` for edges e (any shape, all broadcast together) and the offsets d
    of a point from their starts: t = clip(<d, e> / |e|^2, 0, 1), the parameter of the
    point's nearest point on each edge, gradient-safe in any float type (see
    :func:`_nearest_xy`); ``nondeg``: the edge is longer than ``64 eps`` times the longest
    (shorter ones get t = 0)."""
    ee = ex * ex + ey * ey
    de = dx * ex + dy * ey
    finfo = jnp.finfo(ee.dtype)
    inv_scale = 1.0 / _pow2_scale(jax.lax.stop_gradient(jnp.max(ee)))
    ee_n, de_n = ee * inv_scale, de * inv_scale  # exact: the scale is a power of two
    nondeg = jax.lax.stop_gradient(ee_n > (64.0 * finfo.eps) ** 2)
    mid = jax.lax.stop_gradient(nondeg & (de_n > 0) & (de_n < ee_n))
    t = jnp.where(mid, de_n / jnp.where(mid, ee_n, 1.0), jnp.where(nondeg & (de_n >= ee_n), 1.0, 0.0))
    return t, nondeg


def _nearest_xy(vx, vy, px, py):
    """Closest point of every edge to the point, ``(qx (N,), qy (N,))``, and whether the
    point is inside.

    Edges shorter than ``64 eps`` times the longest one count as zero length (rounding
    residues of repeated vertices, of arbitrary direction): they contribute their vertex
    and take no part in the inside test. A polygon of zero area has no inside.

    Gradient-safe in any float type: the edge parameter t = <d, e> / |e|^2 is computed
    from both terms scaled by a power of two near the longest |e|^2 (exact, so the values
    are those of the plain quotient; t is scale-free, so the gradient is too), and the
    division is evaluated only where 0 < t < 1 (the double-where trick): elsewhere t is
    the constant 0 or 1. The quotient's derivative -<d, e> |e|^-4 then stays finite;
    unguarded, 0 * inf gave NaN gradients for short edges in float32.
    """
    vx1, vy1 = _roll1(vx), _roll1(vy)
    ex, ey = vx1 - vx, vy1 - vy
    dx, dy = px - vx, py - vy
    t, nondeg = edge_parameter(ex, ey, dx, dy)
    qx, qy = vx + t * ex, vy + t * ey
    area2 = jnp.sum(vx * vy1 - vx1 * vy)  # twice the signed area
    inside = jnp.all(jnp.where(nondeg, ex * dy - ey * dx >= 0, True)) & jnp.any(nondeg) & (area2 > 0)
    return qx, qy, inside


def project_xy(vx, vy, px, py):
    """:func:`project` on coordinates kept apart: ``(x, y, inside)`` of the projection."""
    qx, qy, inside = _nearest_xy(vx, vy, px, py)
    k = jnp.argmin((px - qx) ** 2 + (py - qy) ** 2)
    return jnp.where(inside, px, qx[k]), jnp.where(inside, py, qy[k]), inside


def project(vertices, point):
    """Euclidean projection of ``point`` (2,) onto the convex polygon.

    Returns ``(projection (2,), inside bool)``. A point inside returns itself, so the
    gradient there is the identity in the point and zero in the vertices; no norm is
    taken, so nothing is ever divided by zero, and the gradients stay finite in float32
    (see ``_nearest_xy``). A polygon of zero area (a segment or a point) has no
    inside and projects onto its boundary.
    """
    x, y, inside = project_xy(vertices[:, 0], vertices[:, 1], point[0], point[1])
    return jnp.stack([x, y]), inside


def safe_norm(x):
    """Euclidean norm over the last axis with a zero (not NaN) gradient at 0."""
    sq = jnp.sum(x * x, axis=-1)
    pos = sq > 0
    return jnp.where(pos, jnp.sqrt(jnp.where(pos, sq, 1.0)), 0.0)


def signed_distance(vertices, point):
    """Distance of ``point`` to the polygon boundary, negative inside [same unit]."""
    qx, qy, inside = _nearest_xy(vertices[:, 0], vertices[:, 1], point[0], point[1])
    dist = jnp.min(safe_norm(jnp.stack([point[0] - qx, point[1] - qy], axis=-1)))
    return jnp.where(inside, -dist, dist)


def support(vertices, direction):
    """Support function h(u) = max_v <v, u>."""
    return jnp.max(vertices @ direction)


# --- NumPy helpers for the Python boundary -------------------------------------------


def convex_hull(points) -> np.ndarray:
    """Convex hull (Andrew's monotone chain), CCW, no repeated or collinear vertices."""
    pts = sorted(set(map(tuple, np.asarray(points, dtype=float))))
    if len(pts) < 3:
        return np.asarray(pts, dtype=float)

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _cross_np(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)


def _cross_np(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def area_np(vertices) -> float:
    v = np.asarray(vertices, dtype=float)
    x, y = v[:, 0], v[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def contains_np(vertices, point, tol: float = 0.0) -> bool:
    v = np.asarray(vertices, dtype=float)
    e = np.roll(v, -1, axis=0) - v
    d = np.asarray(point, dtype=float) - v
    return bool(np.all(e[:, 0] * d[:, 1] - e[:, 1] * d[:, 0] >= -tol))


def halfspaces_to_vertices(a, b) -> np.ndarray:
    """Vertices of the bounded polygon {x | a x <= b} by pairwise line intersection."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    pts = []
    for i in range(len(a)):
        for j in range(i + 1, len(a)):
            m = np.stack([a[i], a[j]])
            if abs(np.linalg.det(m)) < 1e-12:
                continue
            x = np.linalg.solve(m, np.array([b[i], b[j]]))
            if np.all(a @ x <= b + 1e-9):
                pts.append(x)
    if len(pts) < 3:
        raise ValueError("foot.a/foot.b: half-spaces do not bound a polygon with area")
    return convex_hull(np.round(np.asarray(pts), 12))


def hull_of_points(points):
    """Convex hull of M points (M, 2) as an (M, 2) CCW polygon (gift wrapping).

    Fixed output size for ``jit``: once the hull closes, the last hull vertex is
    repeated (zero-length edges). Each wrap step picks, among all points at once, the
    one with the smallest CCW turn from the previous edge direction (the farthest on
    ties), so the cost is M - 1 vectorised steps. Used for the support polygon of both
    feet in double support. Piecewise differentiable in the points.
    """
    m = points.shape[0]
    y_min = jnp.min(points[:, 1])
    low = points[:, 1] <= y_min + 1e-12
    start = jnp.argmin(jnp.where(low, points[:, 0], jnp.inf))
    idx = [start]
    direction = jnp.array([1.0, 0.0], points.dtype)
    done = jnp.asarray(False)
    for _ in range(m - 1):
        c = points[idx[-1]]
        d = points - c
        dist2 = jnp.sum(d * d, axis=-1)
        turn = pseudo_angle(d @ direction, _cross(direction, d))
        # a point a rounding error to the right of the direction is on its line: its turn
        # is near 0, not near a full circle (else a collinear hull corner is skipped and the
        # hull cuts it off, e.g. the toes of two aligned feet whose corners were rotated)
        turn = jnp.where(turn > 4.0 - 64.0 * jnp.finfo(points.dtype).eps, turn - 4.0, turn)
        turn = jax.lax.stop_gradient(jnp.where(dist2 > 0, turn - 1e-9 * dist2, 8.0))
        nxt = jnp.argmin(turn)
        done = done | (nxt == start) | (dist2[nxt] == 0)
        nxt = jnp.where(done, idx[-1], nxt)
        direction = jnp.where(done, direction, d[nxt])
        idx.append(nxt)
    return points[jnp.stack(idx)]
