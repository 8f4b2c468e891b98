"""Re-planning the rest of the walk with an adjusted footstep (GeneratorParams.replan):
the shift gain against the DCM plan, the tick's update against re-planning, recovery."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import dcmjax as d
from dcmjax import polygon
from dcmjax.dcm import phase_at
from dcmjax.generator import tick
from dcmjax.push import ankle_terms, plan_shift_gain

from .conftest import random_walk

durations = st.tuples(st.floats(0.2, 1.0), st.floats(0.03, 0.4), st.floats(0.6, 1.1))


@jax.jit
def _shift_response(feet, gait, t, index):
    """(f from plan_shift_gain, xi(feet with p_index.. p_n moved by +1 m in x) - xi(feet))."""
    n = feet.shape[0] - 1
    ph = phase_at(gait, n, t)
    moved = feet.at[:, 0].add(jnp.where(jnp.arange(n + 1) >= index, 1.0, 0.0))
    dxi = d.dcm_at.raw(d.plan_dcm.raw(moved, gait), gait, t).xi - d.dcm_at.raw(d.plan_dcm.raw(feet, gait), gait, t).xi
    return plan_shift_gain(ankle_terms(feet, gait, ph), n), dxi


@given(st.integers(2, 6), st.integers(0, 2**31 - 1), durations, st.floats(0, 1))
def test_shift_gain_is_the_plans_response_to_moving_the_rest_of_it(n_steps, seed, dur, frac):
    gait = d.Gait(t_ss=dur[0], t_ds=dur[1], com_height=dur[2])
    feet = jnp.asarray(random_walk(np.random.default_rng(seed), n_steps))  # yawed, turning
    n = len(feet) - 1
    t = float(gait.t_start) + frac * (n - 1) * float(gait.t_step) * (1 - 1e-9)
    index = int(ankle_terms(feet, gait, phase_at(gait, n, t)).index)
    if index < 0:
        return
    f, dxi = _shift_response(feet, gait, t, index)
    np.testing.assert_allclose(dxi[:2], [float(f), 0.0], atol=1e-9)  # the DCM is linear in the footsteps


def assert_moved_by_replan(footsteps_after, footsteps_before, out, replan) -> bool:
    """The tick moved footstep ``out.index`` by ``out.dp``, every later one by replan x dp
    and none before; nothing where no footstep moved (then returns False)."""
    k = int(out.index)
    moved = np.asarray(footsteps_after) - np.asarray(footsteps_before)
    if k < 0:
        np.testing.assert_array_equal(moved, 0.0)
        return False
    dp = np.asarray(out.dp)
    np.testing.assert_allclose(moved[k, :2], dp, atol=1e-14)
    np.testing.assert_allclose(moved[k + 1 :, :2], np.broadcast_to(replan * dp, moved[k + 1 :, :2].shape), atol=1e-14)
    np.testing.assert_array_equal(moved[:k], 0.0)
    return True


@given(st.integers(3, 6), st.integers(0, 2**31 - 1), st.floats(0, 1), st.floats(0, 1),
       st.tuples(st.floats(-0.08, 0.08), st.floats(-0.08, 0.08)))
def test_tick_with_replan_equals_replanning_the_moved_walk(n_steps, seed, frac, replan, err):
    gait = d.Gait()
    params = d.GeneratorParams(gait=gait, foot=d.FootShape.rectangle(0.10, 0.06), replan=replan,
                               limits=d.StepLimits(1.0, 1.0, 0.0, 0.2))  # wide: clips only a crossing step
    feet = jnp.asarray(d.straight_walk(n_steps))
    n = len(feet) - 1
    t = float(gait.t_start) + frac * (n - 1) * float(gait.t_step) * (1 - 1e-9)
    plan = d.plan_dcm(feet, gait)
    xi = d.dcm_at(plan, gait, t).xi.at[:2].add(jnp.asarray(err))
    st_, out = d.generator_tick(params, d.init_state(feet), d.GeneratorInputs(jnp.asarray(t), xi, jnp.zeros(2)))
    if not assert_moved_by_replan(st_.footsteps, feet, out, replan):
        return
    dp = np.asarray(out.dp)
    # the tick's reference is that of the moved walk (linear update, exact) ...
    ref2 = d.dcm_at(d.plan_dcm(st_.footsteps, gait), gait, t)
    np.testing.assert_allclose(out.xi_ref, ref2.xi, atol=1e-12)
    # ... and what is left of the error lies in the ankle set, on its edge where a step was needed
    # (unless the limits clipped the step: a lateral step never crosses the stance foot)
    if not np.allclose(dp, np.asarray(out.dp_unlimited), atol=1e-15):
        return
    poly = d.ankle_set(d.plan_dcm(st_.footsteps, gait), gait, params.foot, t)
    sd = float(polygon.signed_distance(poly, (xi - out.xi_ref)[:2]))
    assert sd < 1e-9
    if np.abs(dp).max() > 0:
        assert abs(sd) < 1e-9


def test_replan_zero_is_the_paper_bit_for_bit_and_bad_values_are_refused():
    gait = d.Gait()
    base = d.GeneratorParams(gait=gait, foot=d.FootShape.rectangle(0.10, 0.06))
    feet = jnp.asarray(d.straight_walk(6))
    t = float(gait.t_start) + float(gait.t_step) + 0.1
    xi = d.dcm_at(d.plan_dcm(feet, gait), gait, t).xi + jnp.array([0.06, -0.04, 0.0])
    inp = d.GeneratorInputs(jnp.asarray(t), xi, jnp.zeros(2))
    a = tick(base, d.init_state(feet), inp)
    b = tick(base._replace(replan=jnp.asarray(0.0)), d.init_state(feet), inp)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    for bad in (-0.1, 1.5):
        with pytest.raises(ValueError, match="params.replan"):
            d.generator_tick(base._replace(replan=bad), d.init_state(feet), inp)


def test_with_replan_the_walk_goes_on_from_where_it_stepped():
    gait = d.Gait()
    params = d.GeneratorParams(gait=gait, foot=d.FootShape.rectangle(0.10, 0.06), replan=1.0)
    feet = jnp.asarray(d.straight_walk(8))
    b, dt = gait.b, 1e-3
    push_t = float(gait.t_start) + 2 * float(gait.t_step) + 0.05
    n_ticks = int((float(d.walk_duration(gait, len(feet))) + 2.0) / dt)

    @jax.jit
    def closed_loop(p):
        xi0 = d.dcm_at.raw(d.plan_dcm.raw(feet, gait), gait, 0.0).xi

        def body(carry, k):
            s, xi = carry
            t_ = k * dt
            xi = xi.at[0].add(jnp.where(jnp.abs(t_ - push_t) < dt / 2, 0.12, 0.0))  # forward push
            s, out = tick(p, s, d.GeneratorInputs(t_, xi, jnp.zeros(2)))
            return (s, xi + dt * (xi - out.vrp_cmd) / b), None

        return jax.lax.scan(body, (d.init_state(feet), xi0), jnp.arange(n_ticks))[0]

    s, xi = closed_loop(params)
    fs = np.asarray(s.footsteps)
    k = int(np.argmax(np.abs(fs[:, 0] - np.asarray(feet)[:, 0]) > 1e-6))  # the first moved footstep
    assert fs[k, 0] > feet[k, 0] + 0.05  # stepped forward ...
    # ... and every later step keeps the planned step length (the walk went on from there)
    np.testing.assert_allclose(np.diff(fs[k:, 0]), np.diff(np.asarray(feet)[k:, 0]), atol=1e-9)
    np.testing.assert_allclose(xi, d.plan_dcm(s.footsteps, gait).vrp_waypoints[-1], atol=1e-3)  # at rest
    s0, _ = closed_loop(params._replace(replan=0.0))  # the paper's: the later footsteps stay put
    np.testing.assert_allclose(np.asarray(s0.footsteps)[k + 1 :], np.asarray(feet)[k + 1 :], atol=1e-12)


def test_replan_option_reaches_the_generator_and_is_range_checked(tmp_path):
    from experiments import fig5_polar_sweep as F
    from experiments.robot_args import resolve

    for flag, want in ((None, 0.0), ("0.5", 0.5), ("1", 1.0)):  # the paper by default
        a = F.parse(["--backend", "lip", "--out", str(tmp_path)] + ([] if flag is None else ["--replan", flag]))
        resolve(a)
        assert float(F.lip_params_from_args(a).gen.replan) == want
    common = ["--backend", "lip", "--directions", "4", "--no-progress", "--out", str(tmp_path / "x")]
    with pytest.raises(SystemExit, match=r"replan: must lie in \[0, 1\], got 1.5"):
        F.main(common + ["--replan", "1.5"])
    assert not (tmp_path / "x" / "cells.jsonl").exists()  # refused before any rollout
