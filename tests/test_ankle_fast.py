"""The constant-foot projection onto the ankle set (dcmjax.ankle_fast, issue 13) against the
general merge of dcmjax.polygon, the one-pass nearest lane, and the phase index
computed without a reduction."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import dcmjax as d
from dcmjax import ankle_fast, polygon
from dcmjax.ankle_fast import nearest_on_lanes
from dcmjax.dcm import phase_at

# quarter turns and equal yaws make edges of the two feet exactly parallel: the merge's ties
_yaw = st.one_of(st.floats(-7.0, 7.0), st.sampled_from([0.0, np.pi / 2, np.pi, -np.pi / 2, 2 * np.pi]))
_scale = st.one_of(st.floats(-1.5, 1.5), st.just(0.0))


def _general(vertices, c_cur, c_next, yaw_cur, yaw_next, px, py):
    vx, vy = vertices[:, 0], vertices[:, 1]
    ax, ay = polygon.rotate_xy(vx, vy, yaw_cur)
    bx, by = polygon.rotate_xy(vx, vy, yaw_next)
    sx, sy = polygon.minkowski_sum_xy(c_cur * ax, c_cur * ay, c_next * bx, c_next * by)
    return polygon.project_xy(sx, sy, px, py)


_general_jit = jax.jit(_general)


def _foot(kind: int):
    if kind == 0:
        return d.FootShape.rectangle(0.10, 0.06)
    if kind == 1:  # a hexagon, no two edges parallel to the axes
        a = np.linspace(0, 2 * np.pi, 6, endpoint=False) + 0.3
        return d.FootShape.from_vertices(np.stack([0.09 * np.cos(a), 0.05 * np.sin(a)], axis=1))
    # a triangle with a repeated vertex (a zero-length edge) and an off-centre origin
    return d.FootShape(jnp.asarray([[-0.04, -0.03], [0.08, -0.02], [0.08, -0.02], [-0.03, 0.05]]))


_tables = {k: ankle_fast.sum_tables(np.asarray(_foot(k).vertices)) for k in range(3)}
_fast_jit = {k: jax.jit(lambda *a, tb=tb: ankle_fast.project_on_sum(tb, *a)) for k, tb in _tables.items()}


@given(st.integers(0, 2), _scale, _scale, _yaw, _yaw, st.floats(-0.3, 0.3), st.floats(-0.3, 0.3))
def test_projection_equals_the_general_merge(kind, c_cur, c_next, yaw_cur, yaw_next, px, py):
    # yaw_next = yaw_cur + a quarter turn exactly, half of the time: parallel edges
    vertices = np.asarray(_foot(kind).vertices)
    x, y, inside = _fast_jit[kind](c_cur, c_next, yaw_cur, yaw_next, px, py)
    gx, gy, g_inside = _general_jit(vertices, c_cur, c_next, yaw_cur, yaw_next, px, py)
    np.testing.assert_allclose([x, y], [gx, gy], atol=1e-12)
    if max(abs(c_cur), abs(c_next)) > 0:
        # on the boundary the two may call it either way; elsewhere they agree
        if not np.allclose([px, py], [gx, gy], atol=1e-12) or not g_inside:
            assert bool(inside) == bool(g_inside) or np.hypot(px - gx, py - gy) < 1e-12


@pytest.mark.parametrize("kind", [0, 1, 2])
def test_projection_at_every_parallel_yaw(kind):
    """Each breakpoint of the tables (edges of the two feet parallel) and beside it: the
    projection of points all round the sum equals the general merge's."""
    tb, vertices = _tables[kind], np.asarray(_foot(kind).vertices)
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    pts = 0.2 * np.stack([np.cos(a), np.sin(a)], axis=1)
    for b in tb.breaks:
        for rel in (b - 1e-9, b, b + 1e-9):
            for px, py in pts:
                fast = _fast_jit[kind](0.7, 0.4, 0.3, 0.3 + rel, px, py)
                gen = _general_jit(vertices, 0.7, 0.4, 0.3, 0.3 + rel, px, py)
                np.testing.assert_allclose(fast[:2], gen[:2], atol=1e-12)


def test_projection_float32_matches_float64():
    tb = _tables[1]
    rng = np.random.default_rng(3)
    args = rng.uniform([-0.2, 0.0, -4, -4, -0.2, -0.2], [1.2, 1.0, 4, 4, 0.2, 0.2], size=(400, 6))
    f = jax.jit(jax.vmap(lambda *a: ankle_fast.project_on_sum(tb, *a)[:2]))
    hi = np.stack(f(*[jnp.asarray(c, jnp.float64) for c in args.T]), axis=1)
    lo = np.stack(f(*[jnp.asarray(c, jnp.float32) for c in args.T]), axis=1)
    assert lo.dtype == np.float32
    assert np.max(np.abs(lo - hi)) < 2e-6


def test_projection_gradient_against_finite_differences():
    tb, vertices = _tables[0], np.asarray(_foot(0).vertices)

    def fast(x):
        return jnp.sum(jnp.stack(ankle_fast.project_on_sum(tb, x[0], x[1], x[2], x[3], x[4], x[5])[:2]) * jnp.array([1.0, 0.7]))

    def gen(x):
        return jnp.sum(jnp.stack(_general(vertices, x[0], x[1], x[2], x[3], x[4], x[5])[:2]) * jnp.array([1.0, 0.7]))

    h = 1e-6
    for x in ([0.8, 0.3, 0.2, 0.5, 0.15, 0.09], [0.6, 0.05, -0.4, 1.0, -0.1, 0.2], [0.9, 0.5, 0.1, 0.13, 0.01, 0.3],
              [0.9, 0.5, 0.1, 0.1, 0.01, 0.3]):
        x = jnp.asarray(x)
        g = jax.grad(fast)(x)
        np.testing.assert_allclose(g, jax.grad(gen)(x), atol=1e-9)
        if x[2] == x[3]:  # equal yaws: parallel edges, a kink in the relative yaw; the sum of both is smooth
            continue
        fd = [(fast(x.at[i].add(h)) - fast(x.at[i].add(-h))) / (2 * h) for i in range(6)]
        np.testing.assert_allclose(g, fd, atol=1e-6)
    # at c_next = 0 (single support) the sum has a kink in c_next (a negative scale is the
    # reflected foot): the gradient is the one-sided one, from the sums that exist
    x = jnp.asarray([0.6, 0.0, -0.4, 1.0, -0.1, 0.2])
    g = jax.grad(fast)(x)
    assert abs(g[1] - (fast(x.at[1].add(h)) - fast(x)) / h) < 1e-5
    g32 = jax.grad(fast)(jnp.asarray([0.8, 1e-30, 0.2, 0.5, 0.15, 0.09], jnp.float32))
    assert np.all(np.isfinite(g32))


def test_sum_tables_rejects_a_clockwise_foot():
    cw = np.asarray(d.FootShape.rectangle(0.1, 0.06).vertices)[::-1]
    with pytest.raises(ValueError, match="foot.vertices"):
        ankle_fast.sum_tables(cw)


@given(st.integers(1, 12).flatmap(lambda n: st.tuples(st.lists(st.floats(-1, 1), min_size=n, max_size=n),
                                                      st.lists(st.floats(-1, 1), min_size=n, max_size=n))))
def test_nearest_on_lanes_is_argmin_and_any(lanes):
    d2, q = jnp.asarray(lanes[0]) ** 2, jnp.asarray(lanes[1])
    outside = q > 0.5
    k = int(jnp.argmin(d2))  # the first of equal distances
    for fn in (nearest_on_lanes, jax.jit(nearest_on_lanes)):
        qx, qy, out = fn(d2, q, q + 1.0, outside)
        assert float(qx) == float(q[k]) and float(qy) == float(q[k] + 1.0)  # one lane for both
        assert bool(out) == bool(jnp.any(outside))


@given(st.floats(0.2, 1.2), st.floats(0.02, 0.4), st.floats(0.0, 2.0), st.integers(2, 14),
       st.integers(-3, 20), st.sampled_from([-1, 0, 1]))
def test_phase_step_count_is_the_count_of_boundaries_passed(t_ss, t_ds, t_start, n, j, nudge):
    """The step index from the quotient equals the count of the boundaries j T_step passed
    (the reduction it replaces), on the boundaries, one ulp beside them and in between."""
    for dtype in (jnp.float32, jnp.float64):
        gait = d.Gait(t_ss=jnp.asarray(t_ss, dtype), t_ds=jnp.asarray(t_ds, dtype), com_height=0.9,
                      t_start=jnp.asarray(t_start, dtype))
        t_step = gait.t_step
        t = gait.t_start + jnp.asarray(j, dtype) * t_step
        t = t + nudge * jnp.asarray(np.finfo(dtype).eps, dtype) * jnp.maximum(jnp.abs(t), 1.0)
        tau = t - gait.t_start
        count = jnp.sum(tau >= jnp.arange(1, n) * t_step)
        in_walk = (tau >= 0) & (count < n - 1)
        ph = phase_at(gait, n, t)
        expect = 0 if tau < 0 else (int(count) + 1 if in_walk else n)
        assert int(ph.step) == expect


def test_select_first_is_jnp_select():
    from dcmjax._select import select_first

    x = jnp.linspace(-2, 2, 41)
    conds = [x < -1, x < 0.5, x > 1.5]
    choices = [x * 2, -x, jnp.full_like(x, 7.0)]
    np.testing.assert_array_equal(select_first(conds, choices, 3.0), jnp.select(conds, choices, 3.0))
    np.testing.assert_array_equal(select_first([x > 0], [1], -1), jnp.select([x > 0], [1], -1))
    with pytest.raises(ValueError, match="select_first"):
        select_first(conds, choices[:2], 0.0)
