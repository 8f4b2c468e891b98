"""dcmjax.hull: the projection onto the convex hull of a point set from its boundary pairs,
against polygon.project on the gift-wrapped hull (polygon.hull_of_points)."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from dcmjax import hull, polygon

_FOOT = np.asarray(polygon.rectangle(0.095, 0.0475))  # the LIP's real foot (19 x 9.5 cm)


def _feet(pose_a, pose_b):
    """The 8 corners of two feet at (x, y, yaw) poses, as the LIP's support polygon takes them."""
    return jnp.concatenate([polygon.rotate(_FOOT, p[2]) + jnp.asarray(p[:2]) for p in (pose_a, pose_b)])


def _reference(points, p):
    return polygon.project(polygon.hull_of_points(points), p)


def _new(points, p):
    return hull.project_on_hull(hull.hull_edges(points), p)


_ref_jit, _new_jit = jax.jit(_reference), jax.jit(_new)

_yaw = st.one_of(st.floats(-3.2, 3.2), st.sampled_from([0.0, np.pi / 2, np.pi]))
_pose = st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3), _yaw)


@given(_pose, st.one_of(_pose, st.just(None)), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.booleans())
def test_projection_onto_two_feet_equals_the_gift_wrapped_hull(pose_a, pose_b, px, py, aligned):
    # pose_b None: both feet in one place (every corner twice); aligned: the same yaw and x
    # (collinear edges on the hull), as when the feet stand side by side
    if pose_b is None:
        pose_b = pose_a
    elif aligned:
        pose_b = (pose_a[0], pose_b[1], pose_a[2])
    points, p = _feet(pose_a, pose_b), jnp.asarray([px, py])
    (rx, r_in), (nx, n_in) = _ref_jit(points, p), _new_jit(points, p)
    np.testing.assert_allclose(nx, rx, atol=1e-12)
    if not np.allclose(rx, p, atol=1e-12):  # off the boundary both call it alike
        assert bool(n_in) == bool(r_in)


@given(st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=3, max_size=8),
       st.floats(-1.5, 1.5), st.floats(-1.5, 1.5))
def test_projection_onto_random_points_equals_the_gift_wrapped_hull(pts, px, py):
    points, p = jnp.asarray(pts), jnp.asarray([px, py])
    (rx, _), (nx, _) = _ref_jit(points, p), _new_jit(points, p)
    np.testing.assert_allclose(nx, rx, atol=1e-9)


def test_collinear_points_have_no_inside():
    points = jnp.asarray([[0.0, 0.0], [1.0, 0.0], [0.5, 0.0], [2.0, 0.0]])
    x, inside = _new(points, jnp.asarray([0.7, 0.3]))
    assert not bool(inside)
    np.testing.assert_allclose(x, [0.7, 0.0], atol=1e-15)


def test_gradients_equal_the_gift_wrapped_hull_and_stay_finite_in_float32():
    rng = np.random.default_rng(4)
    for _ in range(20):
        points = jnp.asarray(rng.uniform(-1, 1, (8, 2)))
        p = jnp.asarray(rng.uniform(-1.5, 1.5, 2))
        for f in (lambda q, p: _reference(q, p)[0].sum(), ):
            g_ref = jax.grad(f, argnums=(0, 1))(points, p)
            g_new = jax.grad(lambda q, p: _new(q, p)[0].sum(), argnums=(0, 1))(points, p)
            for a, b in zip(g_new, g_ref):
                np.testing.assert_allclose(a, b, atol=1e-9)
        g32 = jax.grad(lambda q, p: _new(q, p)[0].sum(), argnums=(0, 1))(points.astype(jnp.float32), p.astype(jnp.float32))
        assert all(np.all(np.isfinite(g)) for g in g32)


def test_projection_float32_matches_float64():
    rng = np.random.default_rng(5)
    for _ in range(50):
        pa = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3])
        pb = rng.uniform([-0.3, -0.3, -3], [0.3, 0.3, 3])
        points, p = _feet(pa, pb), jnp.asarray(rng.uniform(-0.5, 0.5, 2))
        x64, _ = _new_jit(points, p)
        x32, _ = _new_jit(points.astype(jnp.float32), p.astype(jnp.float32))
        np.testing.assert_allclose(x32, x64, atol=2e-6)


def test_gift_wrapping_keeps_a_corner_a_rounding_error_off_a_collinear_edge():
    """Found by the test above: one foot turned by pi (its corners a rounding error off the
    exact coordinates), the other at yaw 0, their edges collinear. hull_of_points took a point
    1e-17 to the right of its direction as a full-circle turn and cut the corner (0.095, 0.2025) off."""
    points = _feet((0.0, 0.25, np.pi), (-0.25, 0.25, 0.0))
    x, _ = polygon.project(polygon.hull_of_points(points), jnp.asarray([0.0, 0.0]))
    np.testing.assert_allclose(x, [0.0, 0.2025], atol=1e-12)
    assert np.min(np.abs(np.asarray(polygon.hull_of_points(points)) - [0.095, 0.2025]).sum(axis=1)) < 1e-12
