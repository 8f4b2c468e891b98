"""Convex polygon primitives: Minkowski sum, projection, representations."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

import dcmjax as d
from dcmjax import polygon

dims = st.floats(0.01, 0.3)
angles = st.floats(-np.pi, np.pi)
scales = st.floats(0.0, 1.0)


def _dirs(k=64):
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def _random_convex(rng, k):
    pts = rng.normal(size=(40, 2)) * rng.uniform(0.02, 0.2, size=2)
    hull = polygon.convex_hull(pts)
    idx = np.linspace(0, len(hull) - 1, min(k, len(hull))).astype(int)
    return polygon.convex_hull(hull[idx])


@given(dims, dims, angles, dims, dims, angles, scales, scales)
def test_minkowski_sum_support_function(l1, w1, y1, l2, w2, y2, s1, s2):
    a = s1 * polygon.rotate(polygon.rectangle(l1, w1), y1)
    b = s2 * polygon.rotate(polygon.rectangle(l2, w2), y2)
    m = polygon.minkowski_sum(a, b)
    assert m.shape == (8, 2)
    u = _dirs()
    np.testing.assert_allclose((np.asarray(m) @ u.T).max(axis=0),
                               (np.asarray(a) @ u.T).max(axis=0) + (np.asarray(b) @ u.T).max(axis=0), atol=1e-12)
    # CCW and convex: every turn is a left turn (or straight)
    e = np.asarray(polygon.edges(m))
    cross = e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1)
    assert np.all(cross >= -1e-12)
    np.testing.assert_allclose(float(polygon.area(m)), polygon.area_np(polygon.convex_hull(
        (np.asarray(a)[:, None] + np.asarray(b)[None]).reshape(-1, 2))), atol=1e-12)


@given(st.integers(0, 2**31 - 1), st.integers(3, 9), st.integers(3, 9))
def test_minkowski_sum_general_polygons(seed, ka, kb):
    rng = np.random.default_rng(seed)
    a, b = _random_convex(rng, ka), _random_convex(rng, kb)
    m = np.asarray(polygon.minkowski_sum(jnp.asarray(a), jnp.asarray(b)))
    u = _dirs(128)
    np.testing.assert_allclose((m @ u.T).max(0), (a @ u.T).max(0) + (b @ u.T).max(0), atol=1e-12)


def _brute_projection(v, p):
    best, bq = np.inf, None
    for k in range(len(v)):
        a, e = v[k], v[(k + 1) % len(v)] - v[k]
        t = np.clip(np.dot(p - a, e) / max(np.dot(e, e), 1e-300), 0, 1) if np.dot(e, e) > 0 else 0.0
        q = a + t * e
        if np.sum((p - q) ** 2) < best:
            best, bq = np.sum((p - q) ** 2), q
    return (p if polygon.contains_np(v, p) else bq), polygon.contains_np(v, p)


@given(dims, dims, angles, scales, dims, dims, angles, st.floats(-0.6, 0.6), st.floats(-0.6, 0.6))
def test_projection_matches_brute_force(l1, w1, y1, s, l2, w2, y2, px, py):
    poly = polygon.minkowski_sum(polygon.rotate(polygon.rectangle(l1, w1), y1), s * polygon.rotate(polygon.rectangle(l2, w2), y2))
    p = np.array([px, py])
    q, inside = polygon.project(poly, p)
    qb, ib = _brute_projection(np.asarray(poly), p)
    np.testing.assert_allclose(q, qb, atol=1e-12)
    # the projection is the nearest point of the set: no vertex is closer than it
    assert np.linalg.norm(p - np.asarray(q)) <= np.min(np.linalg.norm(np.asarray(poly) - p, axis=1)) + 1e-12
    sd = float(polygon.signed_distance(poly, p))
    assert (sd <= 0) == bool(inside) or abs(sd) < 1e-12
    np.testing.assert_allclose(abs(sd), np.linalg.norm(p - np.asarray(qb)) if not ib else abs(sd), atol=1e-12)


def test_projection_gradients_are_safe():
    poly = polygon.rectangle(0.05, 0.03)
    jac = jax.jacfwd(lambda p: polygon.project(poly, p)[0])
    np.testing.assert_allclose(jac(jnp.array([0.01, 0.0])), np.eye(2))  # inside: identity
    g_out = jac(jnp.array([0.2, 0.0]))  # outside an edge: normal component removed
    np.testing.assert_allclose(g_out, np.diag([0.0, 1.0]), atol=1e-12)
    # gradient in the polygon size, inside and outside, and through a point polygon
    f = lambda s, p: jnp.sum(polygon.project(polygon.rectangle(0.05 * s, 0.03 * s), p)[0])
    for p in ([0.0, 0.0], [0.2, 0.1], [0.05, 0.03]):
        g = jax.grad(f)(1.0, jnp.array(p))
        assert np.isfinite(g)
    g0 = jax.grad(f)(0.0, jnp.array([0.2, 0.1]))
    assert np.isfinite(g0)
    sd = jax.grad(lambda p: polygon.signed_distance(0.0 * poly, p))(jnp.zeros(2))
    assert np.all(np.isfinite(sd))


def test_point_polygon_has_no_inside():
    q, inside = polygon.project(jnp.zeros((4, 2)), jnp.array([0.1, 0.2]))
    assert not bool(inside)
    np.testing.assert_allclose(q, 0.0)


def test_foot_representations_agree():
    rect = d.FootShape.rectangle(0.19, 0.095)
    a = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], float)
    b = np.array([0.095, 0.095, 0.0475, 0.0475])
    h = d.FootShape.from_halfspaces(a, b)
    v = d.FootShape.from_vertices(np.asarray(rect.vertices)[::-1])  # any order
    u = _dirs()
    for other in (h, v):
        np.testing.assert_allclose((np.asarray(other.vertices) @ u.T).max(0), (np.asarray(rect.vertices) @ u.T).max(0), atol=1e-12)
    hexagon = d.FootShape.from_vertices([[0.1, 0], [0.05, 0.04], [-0.05, 0.04], [-0.1, 0], [-0.05, -0.04], [0.05, -0.04]])
    assert hexagon.vertices.shape == (6, 2) and polygon.area_np(hexagon.vertices) > 0


def test_minkowski_sum_of_a_scaled_foot_with_a_repeated_vertex_under_jit():
    """A repeated vertex scaled by c != 1 leaves an edge of an FMA residue (about 1 ulp, any
    direction) in the compiled sum; it must count as zero length, not be ranked among the
    real edges (it had broken the merge: a vertex out of order, points inside projected)."""
    f = np.array([[-0.04, -0.03], [0.08, -0.02], [0.08, -0.02], [-0.03, 0.05]])
    hull = polygon.convex_hull(f)

    def summed(v, c1, c2):
        return polygon.minkowski_sum_xy(c1 * v[:, 0], c1 * v[:, 1], c2 * v[:, 0], c2 * v[:, 1])

    for c1, c2 in ((0.0, 1.25), (0.5, 1.25), (1.3, 0.7)):
        x, y = jax.jit(summed)(f, c1, c2)
        m = np.stack([x, y], axis=1)
        u = _dirs()
        np.testing.assert_allclose((m @ u.T).max(axis=0), (c1 + c2) * (hull @ u.T).max(axis=0), atol=1e-12)
        e = np.roll(m, -1, axis=0) - m
        assert np.all(e[:, 0] * np.roll(e[:, 1], -1) - e[:, 1] * np.roll(e[:, 0], -1) >= -1e-15)  # convex, CCW
        assert bool(polygon.project_xy(x, y, 0.0, 0.0)[2])
