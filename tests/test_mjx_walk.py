"""The walking MJX humanoid on the DCM generator (CPU, CI-affordable: batch 4, 2.75 s)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st


def test_short_walk_does_not_fall_and_huge_push_does(walker):
    r = walker.evaluate(np.array([1.0, 0.0, 1.0, 1.0]), np.deg2rad([0.0, 0.0, 180.0, 90.0]),
                        np.array([0.0, 0.0, 10.0, 300.0]))
    assert r["recovered"][:3].all(), r
    assert r["max_xi_error"][0] < 0.05  # DCM tracked to a few cm while walking
    assert r["max_footstep_change"][1] == 0.0  # stepping off: the footsteps never move
    assert r["max_footstep_change"][2] > 0.01  # a 10 N s backward push moves the next footstep
    assert not r["recovered"][3] and np.isfinite(r["t_fall"][3])  # 300 N s sideways: a fall


def test_one_compiled_program_serves_other_parameters(walker):
    """The parameters are an argument of the sweep's program, not constants baked into it:
    another parameter set (here a re-planning walk, as --replan or a tuner's --params give)
    reuses the compiled program, and what it computes is that set's walk."""
    cols = (np.array([1.0, 1.0]), np.deg2rad([0.0, 180.0]), np.array([25.0, 25.0]))
    base = walker.params
    plain = walker.evaluate(*cols)
    n_programs = walker._run.jitted.plain._cache_size()
    try:
        walker.params = base._replace(gen=base.gen._replace(replan=1.0))
        replanned = walker.evaluate(*cols)
    finally:
        walker.params = base
    assert walker._run.jitted.plain._cache_size() == n_programs
    assert replanned["max_footstep_change"][1] > 0.01
    assert not np.allclose(replanned["max_xi_error"], plain["max_xi_error"])  # the re-planned walk ran
    again = walker.evaluate(*cols)
    np.testing.assert_array_equal(again["max_xi_error"], plain["max_xi_error"])


def test_backend_runs_the_timing_strategy_apart(walker):
    """Strategy column 2 (ankle+step+timing) runs the timed rollout; columns 0 and 1 the
    plain one, and a mixed batch reports the re-timing (``ss_change``) of each cell."""
    r = walker.evaluate(np.array([2.0, 1.0]), np.zeros(2), np.array([30.0, 30.0]))
    assert r["ss_change"][0] < -0.05  # the capped forward step is shortened
    assert r["ss_change"][1] == 0.0
    assert r["max_footstep_change"][0] > 0.01 and r["max_footstep_change"][1] > 0.01


@pytest.fixture(scope="module")
def stumble_runs():
    """Batch of 3 walks at T_SS/T_DS = 0.7/0.2 s, stepping off: the left swing of step 3 is
    pushed 20 cm along +x (a touchdown error), with eqs. (27)/(28) on and off, and on with
    the generator seeing the DCM 10 ms late."""
    import jax
    import jax.numpy as jnp

    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.sim.common import SwingDisturbance
    from dcmjax.robots import load_robot

    h = load_robot("toro")
    d0, feet, p0 = W.walk_setup(h, 6, 0.15, 0.7, 0.2, stepping=0.0)
    gait = p0.gen.gait
    t_ss = gait.single_support_start(3)  # right stance
    n_ticks = int(round((t_ss + 0.7 + 1.6) / float(h.mj.opt.timestep)))
    dtype = d0.qpos.dtype

    def one(stumble, delay):
        dist = SwingDisturbance(jnp.asarray([0.20, 0.0], dtype), t_ss + 0.25, 0.2)
        p = p0._replace(gen=p0.gen._replace(stumble=stumble), swing_dist=dist, xi_delay=delay)
        res, tr = W.rollout(h, p, jnp.asarray(feet, dtype), n_ticks, d0, record=True)
        return res, tr.swing_error, tr.t, (tr.xi, tr.xi_ref, tr.vrp_ref, tr.vrp_cmd, tr.fallen)

    res, swing_error, t, sig = jax.jit(jax.vmap(one))(jnp.asarray([1.0, 0.0, 1.0], dtype),
                                                      jnp.asarray([0.0, 0.0, 0.01], dtype))
    out = jax.tree_util.tree_map(np.asarray, (res, swing_error, t)) + (feet, t_ss + 0.7)
    return out + (jax.tree_util.tree_map(np.asarray, sig), p0)


def test_touchdown_error_recovered_only_with_stumble_adaptation(stumble_runs):
    res, swing_error, t, feet, t_td, _, _ = stumble_runs
    before = np.searchsorted(t[0], t_td) - 2  # the last single-support tick of the disturbed swing
    # the measured swing error (what eq. (28) reads) shows the disturbance, in both runs
    assert np.all(swing_error[:, before, 0] > 0.17), swing_error[:, before]
    # eq. (27) on: the generator moved footstep 4 to where the foot landed; no fall
    assert not res.fallen[0], res.t_fall
    assert 0.17 < res.footsteps[0, 4, 0] - feet[4, 0] < 0.22
    # off: the plan keeps the old footstep, its VRP lies behind the heel of the landed foot: a fall
    assert res.fallen[1] and t_td < res.t_fall[1] < t_td + 1.6
    np.testing.assert_allclose(res.footsteps[1], feet, atol=1e-6)



@given(com=st.tuples(*[st.floats(-1.0, 1.0)] * 2, st.floats(0.5, 1.3)), vz=st.floats(-2.0, 2.0),
       cop=st.tuples(*[st.floats(-1.0, 1.0)] * 2), mu=st.floats(0.05, 1.5))
def test_ground_force_is_the_lip_law_inside_the_friction_cone(com, vz, cop, mu):
    from dcmjax.wbc.ground_force import ground_force

    kz, dz = 100.0, 20.0
    com, cop = np.asarray(com), np.asarray(cop)
    b, m, g, z0 = 0.3, 76.0, 9.81, 0.91
    f = np.asarray(ground_force(com, vz, cop, z0, b, m, g, kz, dz, mu))
    assert np.all(np.isfinite(f)) and f[2] >= 0.0
    lip_xy = m * (com[:2] - cop) / b**2
    fz = max(m * (g + kz * (z0 - com[2]) - dz * vz), 0.0)
    np.testing.assert_allclose(f[2], fz, rtol=1e-12, atol=1e-9)
    if np.linalg.norm(lip_xy) <= mu * fz:
        np.testing.assert_allclose(f[:2], lip_xy, rtol=1e-12, atol=1e-9)  # untouched inside the cone
    else:  # on the cone, same direction
        np.testing.assert_allclose(np.linalg.norm(f[:2]), mu * fz, rtol=1e-9, atol=1e-9)
        assert f[:2] @ lip_xy >= 0.0
        assert abs(f[0] * lip_xy[1] - f[1] * lip_xy[0]) <= 1e-9 * (1 + np.linalg.norm(lip_xy) ** 2)


def test_generator_sees_the_dcm_xi_delay_late(stumble_runs):
    """xi_delay = 10 ms: the commanded VRP is eq. (10) applied to the DCM of 5 physics steps
    ago; with no delay, to the current one."""
    import dcmjax as d

    res, _, _, _, _, (xi, xi_ref, vrp_ref, vrp_cmd, fallen), p0 = stumble_runs
    b, k_xi = float(p0.gen.gait.b), np.asarray(p0.gen.k_xi)
    for robot, lag in ((0, 0), (2, 5)):
        ks = [k for k in range(10, len(xi[robot]), 97) if not fallen[robot, k]]
        for k in ks:
            want = np.asarray(d.track_dcm(xi[robot, k - lag], xi_ref[robot, k], vrp_ref[robot, k], k_xi, b))
            np.testing.assert_allclose(vrp_cmd[robot, k], want, atol=1e-9)
        assert len(ks) > 20
    moved = [np.abs(xi[2, k - 5] - xi[2, k]).max() for k in range(10, len(xi[2]), 97)]
    assert max(moved) > 1e-3  # the delayed DCM really differs from the current one
    assert not res.fallen[2]  # 10 ms of lag does not undo the stumble recovery


@given(xi0=st.tuples(*[st.floats(-0.5, 0.5)] * 3), n=st.integers(0, 31), seed=st.integers(0, 2**31 - 1))
def test_predict_dcm_solves_eq1_under_piecewise_constant_vrp(xi0, n, seed):
    from dcmjax.sim import mjx_walk_tsc as W

    rng = np.random.default_rng(seed)
    cops = rng.uniform(-0.2, 0.2, (31, 2))
    dt, b = 0.002, 0.3
    got = np.asarray(W.predict_dcm(np.asarray(xi0), cops, n, dt, b))
    want = np.asarray(xi0, float).copy()
    for i in range(n):  # closed form of xi_dot = (xi - v) / b over one step
        want[:2] = cops[i] + (want[:2] - cops[i]) * np.exp(dt / b)
    np.testing.assert_allclose(got, want, atol=1e-12)
    # and against a fine explicit integration of eq. (1)
    x = np.asarray(xi0, float)[:2].copy()
    for i in range(n):
        for _ in range(200):
            x = x + (dt / 200) * (x - cops[i]) / b
    np.testing.assert_allclose(got[:2], x, rtol=2e-5, atol=1e-7)  # Euler, 200 substeps
    assert got[2] == xi0[2]


def test_leaf_ablation_runs_each_variant_and_restores_the_params(walker):
    """experiments.leaf_ablation on the shared walk: a zero push stands and a huge one falls
    in every variant, each variant's parameters are the ones run (the tuned set differs from
    the untuned one in its outcome record only through them), and the backend's parameters
    come back unchanged."""
    from dcmjax.robots import load_robot
    from dcmjax.walk_params import export_params, from_params
    from experiments.leaf_ablation import ablation_variants, run_ablation

    robot = load_robot("toro")
    untuned = export_params(from_params(robot), robot)
    tuned = {**untuned, "k_xi": 4.0, "k_rot": 1000.0, "d_rot": 100.0}
    variants = ablation_variants(tuned, untuned)
    variants = {k: variants[k] for k in ("untuned", "tuned", "tuned, k_rot untuned")}
    base = walker.params
    rows = run_ablation(walker, variants, 180.0, [0.0, 300.0], progress=None)
    assert walker.params is base
    for name, r in rows.items():
        assert r["recovered"] == [True, False], name
        assert r["t_fall_s"][0] is None and r["t_fall_s"][1] > 0
        assert r["strict_ns"] == 0.0
        assert r["params"] == pytest.approx(variants[name])
