"""polygon.project on the gift-wrapped hull (polygon.hull_of_points) against an independent
oracle: the projection onto the convex hull of a point set from all its boundary pairs at once
(a directed pair (i, j) is a boundary segment iff P_j != P_i and no point lies to its right,
within 64 eps; the projection is the nearest point over those segments, and the point is inside
iff it lies left of or on every one). Collinear points give overlapping segments, all on the
boundary, so the oracle needs no ordering and no tie rule. hull.project_points (the
nearest point over all pairs, no hull built) is checked against the same oracle."""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dcmjax import hull, polygon
from dcmjax.polygon import edge_parameter


class HullEdges(NamedTuple):
    """The boundary pairs of conv(points) for M points: ``start`` / ``edge`` (M*M, 2), the
    pair's start P_i and P_j - P_i; ``on_hull`` (M*M,) bool; ``solid``: positive area."""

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


_FOOT = np.asarray(polygon.rectangle(0.095, 0.0475))  # the LIP's real foot (19 x 9.5 cm)


def _feet(pose_a, pose_b):
    """The 8 corners of two feet at (x, y, yaw) poses, as the LIP's support polygon takes them."""
    return jnp.concatenate([polygon.rotate(_FOOT, p[2]) + jnp.asarray(p[:2]) for p in (pose_a, pose_b)])


def _gift_wrapped(points, p):
    return polygon.project(polygon.hull_of_points(points), p)


def _oracle(points, p):
    return project_on_hull(hull_edges(points), p)


_gift_jit, _oracle_jit = jax.jit(_gift_wrapped), jax.jit(_oracle)

_yaw = st.one_of(st.floats(-3.2, 3.2), st.sampled_from([0.0, np.pi / 2, np.pi]))
_pose = st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), _yaw)


def _check_two_feet(project, pose_a, pose_b, px, py, aligned):
    """``project(points, p)`` against the oracle on two feet. pose_b None: both feet in one
    place (every corner twice); aligned: the same yaw and x (collinear edges on the hull),
    as when the feet stand side by side."""
    if pose_b is None:
        pose_b = pose_a
    elif aligned:
        pose_b = (pose_a[0], pose_b[1], pose_a[2])
    points, p = _feet(pose_a, pose_b), jnp.asarray([px, py])
    (rx, r_in), (nx, n_in) = _oracle_jit(points, p), project(points, p)
    np.testing.assert_allclose(nx, rx, atol=1e-12)
    if not np.allclose(rx, p, atol=1e-12):  # off the boundary both call it alike
        assert bool(n_in) == bool(r_in)


_two_feet = given(_pose, st.one_of(_pose, st.just(None)), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.booleans())


@_two_feet
def test_projection_onto_two_feet_equals_the_gift_wrapped_hull(pose_a, pose_b, px, py, aligned):
    _check_two_feet(_gift_jit, pose_a, pose_b, px, py, aligned)


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=8),
       st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_projection_onto_random_points_equals_the_gift_wrapped_hull(pts, px, py):
    points, p = jnp.asarray(pts), jnp.asarray([px, py])
    (rx, _), (nx, _) = _gift_jit(points, p), _oracle_jit(points, p)
    np.testing.assert_allclose(nx, rx, atol=1e-9)


def test_collinear_points_have_no_inside():
    points = jnp.asarray([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
    x, inside = _gift_wrapped(points, jnp.asarray([0.7, 0.3]))
    assert not bool(inside)
    np.testing.assert_allclose(x, [0.7, 0.0], atol=1e-15)


def test_gradients_equal_the_oracle_and_stay_finite_in_float32():
    rng = np.random.default_rng(4)
    for _ in range(20):
        points = jnp.asarray(rng.uniform(-1, 1, (8, 2)))
        p = jnp.asarray(rng.uniform(-1.5, 1.5, 2))
        g_ref = jax.grad(lambda q, p: _gift_wrapped(q, p)[0].sum(), argnums=(0, 1))(points, p)
        g_new = jax.grad(lambda q, p: _oracle(q, p)[0].sum(), argnums=(0, 1))(points, p)
        for a, b in zip(g_new, g_ref):
            np.testing.assert_allclose(a, b, atol=1e-9)
        g32 = jax.grad(lambda q, p: _gift_wrapped(q, p)[0].sum(), argnums=(0, 1))(points.astype(jnp.float32), p.astype(jnp.float32))
        assert all(np.all(np.isfinite(g)) for g in g32)


def test_projection_float32_matches_float64():
    rng = np.random.default_rng(5)
    for _ in range(50):
        pa = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3])
        pb = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3])
        points, p = _feet(pa, pb), jnp.asarray(rng.uniform(-0.5, 0.5, 2))
        x64, _ = _gift_jit(points, p)
        x32, _ = _gift_jit(points.astype(jnp.float32), p.astype(jnp.float32))
        np.testing.assert_allclose(x32, x64, atol=2e-6)


def test_gift_wrapping_keeps_a_corner_a_rounding_error_off_a_collinear_edge():
    """Found by the test above: one foot turned by pi (its corners a rounding error off the
    exact coordinates), the other at yaw 0, their edges collinear. hull_of_points took a point
    1e-17 to the right of its direction as a full-circle turn and cut the corner (0.095, 0.2025) off."""
    points = _feet((0.0, 0.25, np.pi), (-0.25, 0.25, 0.0))
    x, _ = polygon.project(polygon.hull_of_points(points), jnp.asarray([0.0, 0.0]))
    np.testing.assert_allclose(x, [0.0, 0.2025], atol=1e-12)
    assert np.min(np.abs(np.asarray(polygon.hull_of_points(points)) - [0.095, 0.2025]).sum(axis=1)) < 1e-12


# --- hull.project_points: the nearest point over all pairs of points, no hull built ---

_points_jit = jax.jit(hull.project_points)


def _min_width(points) -> float:
    """The hull's smallest width (over its edges: the farthest point from the edge's line)."""
    e = hull_edges(points)
    pts = np.asarray(points)
    best = np.inf
    for a, d, on in zip(np.asarray(e.start), np.asarray(e.edge), np.asarray(e.on_hull)):
        if on:
            cross = d[0] * (pts[:, 1] - a[1]) - d[1] * (pts[:, 0] - a[0])
            best = min(best, np.max(np.abs(cross)) / np.hypot(*d))
    return best


def _spread(points) -> float:
    pts = np.asarray(points)
    return float(np.max(np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))))


@_two_feet
def test_project_points_onto_two_feet_equals_the_oracle(pose_a, pose_b, px, py, aligned):
    _check_two_feet(_points_jit, pose_a, pose_b, px, py, aligned)


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=2, max_size=9),
       st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_project_points_onto_random_points_equals_the_oracle(pts, px, py):
    """Exact to rounding on hulls of some width; on a sliver (all points within W of a line)
    a point inside within 8 eps L^2 / W of a segment may be returned on it: the error is
    below min(W, 8 eps L^2 / W) <= sqrt(8 eps) L (docstring of project_on_pairs)."""
    points, p = jnp.asarray(pts), jnp.asarray([px, py])
    (rx, _), (nx, _) = _oracle_jit(points, p), _points_jit(points, p)
    spread = _spread(points)
    err = float(np.max(np.abs(np.asarray(nx) - np.asarray(rx))))
    assert err <= np.sqrt(8 * np.finfo(float).eps) * spread + 1e-15
    if spread > 0 and _min_width(points) > 0.05 * spread:
        assert err <= 1e-12 * max(spread, 1.0)


def test_project_points_on_a_sliver_stays_within_its_bound():
    # three points, the third 1e-9 off the line of the first two; a point inside the sliver
    w = 1e-9
    points = jnp.asarray([[0.0, 0.0], [1.0, 0.0], [0.5, w]])
    p = jnp.asarray([0.5, 0.5 * w])
    x, _ = hull.project_points(points, p)
    assert float(np.max(np.abs(np.asarray(x) - np.asarray(p)))) <= min(w, 8 * np.finfo(float).eps / w)


def test_project_points_collinear_and_coincident_points_have_no_inside():
    x, inside = hull.project_points(jnp.asarray([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [2.0, 0.0]]),
                                       jnp.asarray([0.7, 0.3]))
    assert not bool(inside)
    np.testing.assert_allclose(x, [0.7, 0.0], atol=1e-15)
    x, inside = hull.project_points(jnp.asarray([[0.2, 0.1]] * 4), jnp.asarray([0.7, 0.3]))
    assert not bool(inside)
    np.testing.assert_allclose(x, [0.2, 0.1], atol=1e-15)


def test_project_points_keeps_the_corner_gift_wrapping_once_cut():
    x, _ = hull.project_points(_feet((0.0, 0.25, np.pi), (-0.25, 0.25, 0.0)), jnp.asarray([0.0, 0.0]))
    np.testing.assert_allclose(x, [0.0, 0.2025], atol=1e-12)


def test_project_points_shares_pairs_between_projections():
    points = _feet((0.0, 0.1, 0.3), (0.05, -0.1, -0.2))
    pairs = hull.point_pairs(points)
    for p in ([0.3, 0.0], [0.0, 0.0], [-0.2, 0.4]):
        a, b = hull.project_on_pairs(pairs, jnp.asarray(p)), hull.project_points(points, jnp.asarray(p))
        np.testing.assert_array_equal(a[0], b[0])


def test_project_points_needs_two_points():
    import pytest

    with pytest.raises(ValueError, match="points"):
        hull.project_points(jnp.zeros((1, 2)), jnp.zeros(2))


def test_project_points_gradients_equal_the_gift_wrapped_hull_and_stay_finite_in_float32():
    rng = np.random.default_rng(7)
    grad = lambda f, q, p: jax.grad(lambda q, p: f(q, p)[0].sum(), argnums=(0, 1))(q, p)
    for k in range(30):
        points = _feet(rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3]), rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3]))
        if k % 3 == 0:
            points = jnp.asarray(rng.uniform(-1, 1, (8, 2)))
        p = jnp.asarray(rng.uniform(-0.6, 0.6, 2))
        for a, b in zip(grad(hull.project_points, points, p), grad(_gift_wrapped, points, p)):
            np.testing.assert_allclose(a, b, atol=1e-9)
        g32 = grad(hull.project_points, points.astype(jnp.float32), p.astype(jnp.float32))
        assert all(np.all(np.isfinite(g)) for g in g32)


def test_project_points_float32_matches_float64():
    rng = np.random.default_rng(8)
    for _ in range(50):
        # feet far from the origin (a walk of some metres): local coordinates keep float32 exact
        off = rng.uniform(-3, 3, 2)
        pa = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3]) + [*off, 0]
        pb = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3]) + [*off, 0]
        points, p = _feet(pa, pb), jnp.asarray(rng.uniform(-0.5, 0.5, 2) + off)
        x64, _ = _points_jit(points, p)
        x32, _ = _points_jit(points.astype(jnp.float32), p.astype(jnp.float32))
        np.testing.assert_allclose(x32, x64, atol=4e-6)
