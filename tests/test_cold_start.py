"""What a cold sweep spends before its first rollout: the standing data's set-up and the
rollout's trace (``tie_carry``)."""

import jax
import jax.numpy as jnp
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dcmjax.sim.common import tie_carry


def _counted_identity(passes):
    """Identity whose vmap rule counts the passes that batch the scan body (jax
    re-processes the body's jaxpr once per widening of the carry); it has a jvp too."""

    @jax.custom_batching.custom_vmap
    def ident_b(x):
        return x

    @ident_b.def_vmap
    def _(axis_size, in_batched, x):
        passes["vmap"] += 1
        return x, in_batched[0]

    @jax.custom_jvp
    def ident(x):
        return ident_b(x)

    @ident.defjvp
    def _(primals, tangents):
        passes["jvp"] += 1
        return ident(primals[0]), tangents[0]

    return ident


def _widening_scan(x, passes, tie):
    """A scan whose carry starts constant and takes on ``x`` one entry per tick, as the
    rollouts' carries do."""
    ident = _counted_identity(passes)

    def body(c, _):
        a, b, flag = c
        xb = ident(x)
        return (xb + 0.5 * a, a + b, flag | (b > 1.0)), None

    c0 = (jnp.zeros(()), jnp.zeros(()), jnp.asarray(False))
    if tie:
        c0 = tie_carry(c0, x)
    return jax.lax.scan(body, c0, jnp.arange(5))[0]


def test_tie_carry_keeps_the_values_and_batches_the_body_once():
    xs = jnp.linspace(0.0, 2.0, 4)
    passes, out = {}, {}
    for tie in (False, True):
        passes[tie] = {"vmap": 0, "jvp": 0}
        out[tie] = jax.vmap(lambda x: _widening_scan(x, passes[tie], tie))(xs)
    for a, b in zip(out[False], out[True]):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert passes[True]["vmap"] == 1 < passes[False]["vmap"]
    jv = {}
    for tie in (False, True):
        passes[tie] = {"vmap": 0, "jvp": 0}
        jv[tie] = jax.jvp(lambda x: _widening_scan(x, passes[tie], tie)[1], (1.0,), (1.0,))
    np.testing.assert_allclose(np.asarray(jv[True]), np.asarray(jv[False]))  # the derivative is untouched


@settings(max_examples=30, deadline=None)
@given(vals=st.lists(st.one_of(st.floats(-1e30, 1e30), st.just(np.inf), st.just(-np.inf)), min_size=1, max_size=4))
def test_tie_carry_adds_an_exact_zero_whatever_the_inputs(vals):
    carry = {"f": jnp.asarray([1.5, -2.0]), "i": jnp.asarray([3, 4], jnp.int32), "b": jnp.asarray(True)}
    tied = tie_carry(carry, jnp.asarray(vals), jnp.asarray(7, jnp.int32))
    for k in carry:
        assert tied[k].dtype == carry[k].dtype
        np.testing.assert_array_equal(np.asarray(tied[k]), np.asarray(carry[k]))


def check_standing_data_types(robot_name: str = "toro") -> None:
    """The scan carry starts from ``standing_data``: its leaves must have the dtypes (and the
    tree the structure) that ``mjx.step`` gives back, in the process's precision; its
    kinematics are C MuJoCo's forward pass at the keyframe."""
    import mujoco
    from mujoco import mjx

    from dcmjax.robots import load_robot
    from dcmjax.sim.mjx_walk_tsc import standing_data

    robot = load_robot(robot_name)
    d0 = standing_data(robot)
    stepped = jax.eval_shape(lambda d: mjx.step(robot.mx, d), d0)
    assert jax.tree_util.tree_structure(d0) == jax.tree_util.tree_structure(stepped)
    for (path, a), b in zip(jax.tree_util.tree_flatten_with_path(d0)[0], jax.tree_util.tree_leaves(stepped)):
        assert (a.dtype, a.shape) == (b.dtype, b.shape), jax.tree_util.keystr(path)
    assert d0.qpos.dtype == (jnp.float64 if jax.config.read("jax_enable_x64") else jnp.float32)
    md = mujoco.MjData(robot.mj)
    md.qpos[:] = np.asarray(robot.qpos0)
    mujoco.mj_forward(robot.mj, md)
    np.testing.assert_allclose(np.asarray(d0.qpos), np.asarray(robot.qpos0), atol=1e-6)
    np.testing.assert_allclose(np.asarray(d0.subtree_com), md.subtree_com, atol=1e-6)
    np.testing.assert_allclose(np.asarray(d0.qfrc_bias), md.qfrc_bias, rtol=1e-5, atol=1e-4)


def test_standing_data_has_the_types_mjx_step_returns_in_float64():
    check_standing_data_types()


def test_standing_data_has_the_types_mjx_step_returns_in_float32():
    """In a process of its own: the suite runs under ``jax_enable_x64``, and a model put on
    the device in float64 steps in float64 whatever the context says."""
    import os
    import subprocess
    import sys

    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = subprocess.run([sys.executable, "-c", "from tests.test_cold_start import check_standing_data_types as c; c()"],
                         cwd=root, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
