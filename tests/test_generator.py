"""The generator tick (Fig. 1): consistency with the plan, push and stumble recovery."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import dcmjax as d
from dcmjax.control import tracking_vrp
from dcmjax.generator import tick

DT = 1e-3


@pytest.fixture(scope="session")
def setup():
    params = d.GeneratorParams(gait=d.Gait(), foot=d.FootShape.rectangle(0.10, 0.06))
    feet = jnp.asarray(d.straight_walk(6))
    return params, feet


def _closed_loop(params, feet, push_time, push_dxi, swing_error_fn, T):
    """DCM dynamics xi' = (xi - v_cmd)/b with the commanded VRP realised exactly, and a
    jump of the DCM (an impulsive push) at ``push_time``."""
    b = params.gait.b
    st0 = d.init_state(feet)
    xi0 = d.dcm_at.raw(d.plan_dcm.raw(feet, params.gait), params.gait, 0.0).xi

    def body(carry, k):
        st, xi = carry
        t = k * DT
        xi = xi.at[:2].add(jnp.where(jnp.abs(t - push_time) < DT / 2, push_dxi, 0.0))
        st, out = tick(params, st, d.GeneratorInputs(t, xi, swing_error_fn(t)))
        xi = xi + DT * (xi - out.vrp_cmd) / b  # explicit Euler; K_xi keeps it stable
        return (st, xi), (out.xi_ref, out.vrp_cmd, out.index, out.dp, xi)

    (st, xi), hist = jax.lax.scan(body, (st0, xi0), jnp.arange(int(T / DT)))
    return st, xi, hist


run = jax.jit(_closed_loop, static_argnames=("swing_error_fn", "T"))


def _zero(t):
    return jnp.zeros(2)


def test_unperturbed_tick_reproduces_the_plan(setup):
    params, feet = setup
    gait = params.gait
    plan = d.plan_dcm(feet, gait)
    st = d.init_state(feet)
    for t in (0.0, 0.5, 1.2, 1.55, 2.3, 4.0, 9.0):
        ref = d.dcm_at(plan, gait, t)
        st2, out = d.generator_tick(params, st, d.GeneratorInputs(jnp.asarray(t), ref.xi, jnp.zeros(2)))
        np.testing.assert_allclose(out.xi_ref, ref.xi, atol=1e-14)
        np.testing.assert_allclose(out.vrp_ref, ref.vrp, atol=1e-14)
        np.testing.assert_allclose(out.vrp_cmd, ref.vrp, atol=1e-14)
        np.testing.assert_allclose(st2.footsteps, feet)
        np.testing.assert_array_equal(out.dp, 0.0)


def test_push_moves_footstep_and_walk_recovers(setup):
    params, feet = setup
    T = float(d.walk_duration(params.gait, len(feet))) + 2.0
    push_t = float(params.gait.t_start) + 2 * float(params.gait.t_step) + 0.05  # SS of step 3
    st, xi, hist = run(params, feet, push_t, jnp.array([0.12, 0.0]), _zero, T)
    moved = np.abs(np.asarray(st.footsteps) - np.asarray(feet)).max(axis=1) > 1e-6
    assert moved[4], "the next footstep must move forward"
    assert np.asarray(st.footsteps)[4, 0] > feet[4, 0] + 0.05
    # the DCM comes to rest over the final VRP of the adjusted plan
    final = d.plan_dcm(st.footsteps, params.gait).vrp_waypoints[-1]
    np.testing.assert_allclose(xi, final, atol=1e-3)
    # with stepping off, no footstep ever moves
    st_off, _, hist_off = run(params._replace(stepping=0.0), feet, push_t, jnp.array([0.12, 0.0]), _zero, T)
    np.testing.assert_array_equal(np.asarray(st_off.footsteps), np.asarray(feet))
    assert np.all(np.asarray(hist_off[2]) == -1) and np.all(np.asarray(hist_off[3]) == 0)
    # a zero push never moves a footstep
    st0, xi0, _ = run(params, feet, push_t, jnp.zeros(2), _zero, T)
    np.testing.assert_allclose(st0.footsteps, feet, atol=1e-12)


def test_tick_update_equals_replanning(setup):
    params, feet = setup
    gait = params.gait
    plan = d.plan_dcm(feet, gait)
    t = float(gait.t_start) + float(gait.t_step) + 0.1
    xi = d.dcm_at(plan, gait, t).xi + jnp.array([0.04, -0.03, 0.0])
    st, out = d.generator_tick(params, d.init_state(feet), d.GeneratorInputs(jnp.asarray(t), xi, jnp.zeros(2)))
    assert int(out.index) == 3
    assert np.abs(out.dp).max() > 0.01
    np.testing.assert_allclose(out.dp, out.dp_unlimited, atol=1e-15)  # within the limits
    ref2 = d.dcm_at(d.plan_dcm(st.footsteps, gait), gait, t)
    np.testing.assert_allclose(out.xi_ref, ref2.xi, atol=1e-14)
    np.testing.assert_allclose(out.xi_dot_ref, ref2.xi_dot, atol=1e-12)
    # error left after the adjustment is the ankle part, on the boundary of the ankle set
    poly = d.ankle_set(plan, gait, params.foot, t)
    assert abs(float(d.polygon.signed_distance(poly, (xi - out.xi_ref)[:2]))) < 1e-9


@pytest.mark.parametrize("timing", [False, True])
def test_xi_step_drives_the_stepping_law_and_only_it(setup, timing):
    """``GeneratorInputs.xi_step``: the footstep follows the DCM the stepping law is given,
    the tracking law (10) the measured one; ``xi_step = xi`` is the default bit for bit."""
    params, feet = setup
    params = params._replace(timing=1.0 if timing else 0.0)
    gait = params.gait
    t = jnp.asarray(float(gait.t_start) + float(gait.t_step) + 0.1)
    xi_plan = d.dcm_at(d.plan_dcm(feet, gait), gait, t).xi
    xi_meas = xi_plan + jnp.array([0.04, -0.03, 0.0])
    st0 = d.init_state(feet, timing=timing)
    tick_ = lambda xi, xs: d.generator_tick(params, st0, d.GeneratorInputs(t, xi, jnp.zeros(2), xs))
    s_def, o_def = tick_(xi_meas, None)
    s_same, o_same = tick_(xi_meas, xi_meas)
    for a, b in zip(jax.tree_util.tree_leaves((s_def, o_def)), jax.tree_util.tree_leaves((s_same, o_same))):
        np.testing.assert_array_equal(a, b)
    # the stepping law sees the plan's DCM: no footstep moves, the tracking acts on xi_meas
    s_quiet, o_quiet = tick_(xi_meas, xi_plan)
    np.testing.assert_array_equal(np.asarray(s_quiet.footsteps), np.asarray(feet))
    np.testing.assert_allclose(o_quiet.xi_ref, xi_plan, atol=1e-12)
    np.testing.assert_allclose(o_quiet.vrp_cmd, tracking_vrp(xi_meas, o_quiet.xi_ref, o_quiet.vrp_ref, params.k_xi,
                                                             gait.b), atol=1e-14)
    # ... and the other way round: a footstep moves on the DCM error of xi_step alone
    s_move, o_move = tick_(xi_plan, xi_meas)
    np.testing.assert_allclose(s_move.footsteps, s_def.footsteps, atol=1e-14)
    assert np.abs(np.asarray(o_move.dp)).max() > 0.01
    with pytest.raises(ValueError, match="inputs.xi_step"):
        tick_(xi_meas, jnp.zeros(2))


def test_stumble_recovery_continuous_and_commits_touchdown(setup):
    params, feet = setup
    gait = params.gait
    err = jnp.array([0.10, 0.0])  # a 10 cm touchdown error on the x axis (Fig. 6)
    i = 2
    t_ss0 = float(gait.t_start) + (i - 1) * float(gait.t_step)
    t_td = t_ss0 + float(gait.t_ss)
    se = lambda t: jnp.where((t >= t_ss0) & (t < t_td), err, 0.0)
    T = t_td + 0.3
    st, xi, hist = run(params._replace(stepping=0.0), feet, -1.0, jnp.zeros(2), se, T)
    xi_ref = np.asarray(hist[0])
    # the footstep landed with the error: the plan now uses the real touchdown position
    np.testing.assert_allclose(np.asarray(st.footsteps)[i + 1, :2], feet[i + 1, :2] + np.asarray(err), atol=1e-12)
    # eq. (28): the reference is continuous (no jump of the size of eq. (27)'s step change)
    jumps = np.abs(np.diff(xi_ref[:, 0]))
    assert jumps.max() < 2e-3
    # and it matches the plan made with v_{i+1} + (t/T_SS) r~ during the single support
    k = int((t_ss0 + 0.3) / DT)
    t = k * DT
    off = d.stumble_offset(err, t - t_ss0, gait.t_ss)
    plan_mod = d.plan_dcm(feet.at[i + 1, :2].add(off), gait)
    np.testing.assert_allclose(xi_ref[k], d.dcm_at(plan_mod, gait, t).xi, atol=1e-12)
    # at touchdown eq. (28) equals eq. (27)
    v_push = d.plan_dcm(feet, gait).vrp_waypoints[i + 1]
    np.testing.assert_allclose(d.stumble_vrp(v_push, err, gait.t_ss, gait.t_ss), v_push + jnp.array([0.1, 0, 0]))


def test_kinematic_limits_hold_for_huge_pushes(setup):
    params, feet = setup
    T = 5.0
    push_t = float(params.gait.t_start) + 2 * float(params.gait.t_step) + 0.05
    st, _, hist = run(params, feet, push_t, jnp.array([0.0, -0.5]), _zero, T)
    f = np.asarray(st.footsteps)
    for k in range(2, len(f)):
        rel = f[k, :2] - f[k - 1, :2]
        assert abs(rel[0]) <= 0.2 + 1e-12
        assert 0.18 - 1e-12 <= abs(rel[1]) <= 0.35 + 1e-12


def test_vmap_over_robots_equals_loop_and_no_retrace(setup):
    params, feet = setup
    rng = np.random.default_rng(1)
    ts = jnp.asarray(rng.uniform(1, 5, 8))
    xis = jnp.asarray(rng.normal(size=(8, 3)) * 0.05 + np.array([0.3, 0, 0.9]))
    ses = jnp.asarray(rng.normal(size=(8, 2)) * 0.02)
    st = d.init_state(feet)
    batched = jax.vmap(lambda t, x, s: tick(params, st, d.GeneratorInputs(t, x, s)))(ts, xis, ses)
    for k in range(8):
        st1, out = d.generator_tick(params, st, d.GeneratorInputs(ts[k], xis[k], ses[k]))
        np.testing.assert_allclose(batched[1].vrp_cmd[k], out.vrp_cmd, atol=1e-13)
        np.testing.assert_allclose(batched[0].footsteps[k], st1.footsteps, atol=1e-13)
    size = d.generator_tick.jitted._cache_size()
    p2 = params._replace(gait=d.Gait(t_ss=0.7, t_ds=0.2), stepping=0.0)
    d.generator_tick(p2, st, d.GeneratorInputs(ts[0] + 1, xis[1], ses[2]))
    assert d.generator_tick.jitted._cache_size() == size


def test_make_tick_equals_generator_tick(setup):
    params, feet = setup
    st = d.init_state(feet)
    inp = d.GeneratorInputs(jnp.asarray(2.3), jnp.array([0.45, 0.05, 0.9]), jnp.zeros(2))
    f = d.make_tick(params)
    st1, vrp_cmd, xi_ref, xi_dot_ref, vrp_ref = f(st, inp)
    st2, out = d.generator_tick(params, st, inp)
    np.testing.assert_allclose(vrp_cmd, out.vrp_cmd, atol=1e-14)
    np.testing.assert_allclose(st1.footsteps, st2.footsteps, atol=1e-14)
    f(st1, inp._replace(t=jnp.asarray(2.301)))
    assert f._cache_size() == 1
    with pytest.raises(ValueError, match="fields"):
        d.make_tick(params, ("vrp_cmd", "nope"))
    with pytest.raises(ValueError, match=r"gait\.t_ss"):
        d.make_tick(params._replace(gait=d.Gait(t_ss=-1.0)))
