"""The walking-humanoid tuner (dcmjax.tune_walk): the parameter map, and forward-mode
gradients through the walking MJX rollout against central finite differences (float64)."""

import json
import math

import jax
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

pytest.importorskip("mujoco.mjx")

from dcmjax import tune_walk as TW  # noqa: E402
from dcmjax.robots import load_robot  # noqa: E402


@given(theta=st.lists(st.floats(-60.0, 60.0), min_size=6, max_size=6))
def test_parameters_stay_inside_their_bounds(theta):
    r = load_robot("toro")
    p = TW.export_params(dict(zip(TW.NAMES, theta)), r)
    sole_l, sole_w = r.defaults["sole"]
    assert 0 < p["foot_length"] < sole_l and 0 < p["foot_width"] < sole_w  # strictly inside the real sole
    assert TW.K_MIN <= p["k_xi"] <= TW.K_MAX and 0 <= p["vel_mix"] <= 1 and TW.SW_MIN <= p["sw_frac"] <= TW.SW_MAX
    assert p["k_rot"] > 0 and p["d_rot"] / p["k_rot"] == pytest.approx(0.1)
    assert all(math.isfinite(v) for v in p.values())


def test_from_params_inverts_to_params():
    r = load_robot("toro")
    p = TW.export_params(TW.from_params(r, 0.12, 0.07, 4.0, 0.3, 1500.0, 0.8), r)
    want = dict(foot_length=0.12, foot_width=0.07, k_xi=4.0, vel_mix=0.3, k_rot=1500.0, sw_frac=0.8)
    for k, v in want.items():
        assert p[k] == pytest.approx(v, rel=1e-9), k
    assert TW.export_params(TW.from_params(r), r)["foot_length"] == pytest.approx(0.10)  # the robot's defaults
    with pytest.raises(ValueError, match="^foot_width"):
        TW.from_params(r, foot_width=0.2)


@pytest.fixture(scope="module")
def small_objective():
    assert jax.config.read("jax_enable_x64"), "float64 needed for the gradient check"
    return TW.make_objective(load_robot("toro"), [30.0], TW.SMALL_CONFIG)


def test_jvp_matches_central_differences(small_objective):
    """One 30 N s forward push 0.05 s into the first right stance, 0.3 s after it (the
    small setting: the whole horizon of what it tunes), along a random direction in theta."""
    obj = small_objective
    theta = TW.from_params(obj.robot)
    rng = np.random.default_rng(0)
    direction = {k: float(v) for k, v in zip(theta, rng.normal(size=len(theta)))}
    chk = TW.directional_check(obj, theta, direction, h=1e-4)
    print(chk)
    assert math.isfinite(chk["jvp"]) and abs(chk["jvp"]) > 1e-4  # a real, nonzero derivative
    assert chk["rel_err"] < 1e-4, chk
    assert chk["n_smooth"] == chk["n_pushes"] == 1 and chk["smooth"]["rel_err"] < 1e-4, chk


def test_tuned_params_are_checked_against_the_robots_sole(tmp_path):
    """A tuning result meant for another sole is refused naming the option, before a tuner
    or sweep runs (the check the mjx-walk tuner makes at start-up for --lip-params)."""
    import json
    import os

    toro = load_robot("toro")
    lip_tuned = os.path.join(os.path.dirname(__file__), "..", "docs", "tune_lip", "tuned.json")
    ok = TW.load_params_for(lip_tuned, toro, "lip_params")
    assert ok["foot_length"] < toro.defaults["sole"][0]
    big = tmp_path / "big.json"
    big.write_text(json.dumps({"params": {**ok, "foot_length": 1.0}}))
    with pytest.raises(ValueError, match="lip_params: the tuned virtual foot 1.000"):
        TW.load_params_for(str(big), toro, "lip_params")
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"log": []}))
    with pytest.raises(ValueError, match="params: .* is not a tuning result"):
        TW.load_params_for(str(bad), toro)


def test_a_shifted_virtual_foot_moves_the_rectangle_and_stays_inside_the_sole(tmp_path):
    """``foot_shift`` moves the virtual foot forward along the foot's x (heel L/2 - s, toe
    L/2 + s), in the tuner's and the sweeps' parameters alike; a shift that takes it past the
    sole or off the foot centre is refused naming the field, before anything runs."""
    from dcmjax.sim.mjx_walk_tsc import default_params
    from dcmjax.walk_params import virtual_foot

    toro = load_robot("toro")
    p = {"foot_length": 0.13, "foot_width": 0.08, "k_xi": 4.0, "foot_shift": 0.015}
    v = np.asarray(virtual_foot(p).vertices)
    assert np.allclose([v[:, 0].min(), v[:, 0].max()], [-0.05, 0.08]) and np.allclose(np.abs(v[:, 1]), 0.04)
    assert np.allclose(np.asarray(virtual_foot({**p, "foot_shift": 0.0}).vertices), np.asarray(
        virtual_foot({k: p[k] for k in ("foot_length", "foot_width")}).vertices))
    # differentiable in the shift: every vertex moves with it one for one
    dv = jax.jacfwd(lambda s: virtual_foot({**p, "foot_shift": s}).vertices)(0.015)
    assert np.allclose(np.asarray(dv)[:, 0], 1.0) and np.allclose(np.asarray(dv)[:, 1], 0.0)
    applied = TW.apply_params(default_params(toro), p)
    assert np.allclose(np.asarray(applied.gen.foot.vertices), v)
    ok = tmp_path / "ok.json"
    ok.write_text(json.dumps({"params": p}))
    assert TW.load_params_for(str(ok), toro)["foot_shift"] == 0.015
    for shift, msg in ((0.04, "does not fit inside toro's sole"), (-0.03, "moves the virtual foot off the foot centre"),
                       (float("nan"), "foot_shift")):
        bad = tmp_path / "bad.json"
        bad.write_text(json.dumps({"params": {**p, "foot_length": 0.13 if shift != -0.03 else 0.05,
                                              "foot_shift": shift}}))
        with pytest.raises(ValueError, match=f"params: .*{msg}"):
            TW.load_params_for(str(bad), toro)


def test_lip_tuner_takes_the_robots_setting_and_needs_its_boundary():
    """The LIP tuner on another robot: its sole bounds the virtual foot, its LIP sweep is the
    boundary (required, the error names it), the small pushes scale with that boundary."""
    import argparse
    import os

    from experiments import tune
    import jax.numpy as jnp

    from .test_robots import G1_XML

    with pytest.raises(SystemExit, match="boundary: the LIP tuner on unitree_g1 needs --boundary"):
        tune.main(["--backend", "lip", "--robot", "unitree_g1", "--mjcf", G1_XML, "--out", "/nonexistent"])
    with pytest.raises(SystemExit, match="boundary: the LIP tuner in the paper's setting"):  # not silently ignored
        tune.main(["--backend", "lip", "--boundary", "no/such/results.json", "--out", "/nonexistent"])
    if not os.path.isfile(G1_XML):
        pytest.skip("the shared G1 model is not in this checkout")
    from dcmjax import tune as T

    lip_g1 = os.path.join(os.path.dirname(__file__), "..", "docs", "fig5_lip_unitree_g1_results.json")
    a = argparse.Namespace(robot="unitree_g1", mjcf=G1_XML, boundary=lip_g1, init=None)
    base, sole, cfg, init, eval_imp, walk = tune._lip_setting(a, T.TuneConfig())
    g1 = load_robot("unitree_g1", mjcf=G1_XML)
    assert sole == tuple(g1.defaults["sole"]) and float(base.mass) == pytest.approx(g1.mass)
    deg = np.arange(cfg.directions) * 360.0 / cfg.directions
    np.testing.assert_allclose(cfg.boundary_ns, TW.boundary_of(lip_g1, deg))
    scale = min(cfg.boundary_ns) / 16.0
    np.testing.assert_allclose(cfg.small_impulses, np.multiply(T.TuneConfig().small_impulses, scale))
    theta = T.from_params(*init, sole=sole)
    e = T.export_params(theta, sole)
    assert e["foot_length"] == pytest.approx(init[0]) and e["foot_width"] == pytest.approx(init[1])
    for x in (-30.0, 30.0):  # the foot stays strictly inside the robot's sole at any theta
        c = T.export_params({**theta, "foot_l": jnp.asarray(x), "foot_w": jnp.asarray(x)}, sole)
        assert 0 < c["foot_length"] < sole[0] and 0 < c["foot_width"] < sole[1]
    with pytest.raises(ValueError, match="foot: must lie strictly inside the real foot 0.18 x 0.06"):
        T.from_params(0.10, 0.07, sole=sole)


@given(alive=st.lists(st.booleans(), min_size=1, max_size=6), b=st.floats(1.0, 80.0))
def test_ladder_area_with_sure_outcomes_is_the_sweeps_first_failure(alive, b):
    """With 0/1 survival the soft maximum is the last rung below the first failure (what the
    Fig. 5 sweep reports on that ladder); raising any rung's survival never lowers it."""
    ladder = tuple(0.5 + 0.15 * k for k in range(len(alive)))
    s = np.asarray(alive, float)[None]
    j, loss = TW.ladder_area(jax.numpy.asarray(s), jax.numpy.asarray([b]), ladder)
    k = int(np.argmin(alive)) if not all(alive) else len(alive)
    want = b * ladder[k - 1] if k > 0 else 0.0
    assert float(j[0]) == pytest.approx(want, rel=1e-12, abs=1e-12)
    assert math.isfinite(float(loss))  # even where every rung fails (J = 0)
    for i in range(len(alive)):
        up = s.copy()
        up[0, i] = min(1.0, up[0, i] + 0.5)
        assert float(TW.ladder_area(jax.numpy.asarray(up), jax.numpy.asarray([b]), ladder)[0][0]) >= float(j[0]) - 1e-12


def test_ladder_loss_is_zero_at_the_boundary_and_counts_the_shortfall():
    b = jax.numpy.asarray([20.0, 40.0])
    j, loss = TW.ladder_area(jax.numpy.ones((2, 3)), b, (0.8, 0.9, 1.0))
    assert np.allclose(j, b) and float(loss) == pytest.approx(0.0, abs=1e-12)
    # the first direction stops at 0.8 b: the area ratio and the shortfall 0.2 / 2 directions
    j, loss = TW.ladder_area(jax.numpy.asarray([[1.0, 0.0, 1.0], [1.0, 1.0, 1.0]]), b, (0.8, 0.9, 1.0), w_worst=2.0)
    ratio = (16.0**2 + 40.0**2) / (20.0**2 + 40.0**2)
    assert float(loss) == pytest.approx(-math.log(ratio) + 2.0 * 0.1, rel=1e-12)


@given(survival=st.lists(st.floats(0.0, 1.0), min_size=6, max_size=6))
def test_floor_penalty_is_zero_iff_every_floor_push_stands(survival):
    """The guard's penalty: sum over directions of 1 - the mean survival over push times;
    0 exactly when every floor push stands, and a fall (survival <= fall_credit 0.5) costs
    at least 0.5, more than a +60 % area earns; finite gradient everywhere."""
    s = np.reshape(survival, (3, 2))
    pen = float(TW.floor_penalty(jax.numpy.asarray(s)))
    assert pen == pytest.approx(float(np.sum(1.0 - s.mean(axis=1))), rel=1e-12, abs=1e-12)
    assert (pen == 0.0) == bool(np.all(s == 1.0))
    one_fall = np.ones((3, 1))
    one_fall[1, 0] = min(survival[0], 0.5)
    assert float(TW.floor_penalty(jax.numpy.asarray(one_fall))) >= 0.5 > -math.log(1.6)
    assert float(TW.floor_penalty(jax.numpy.asarray(s[:, 0]))) == pytest.approx(float(np.sum(1.0 - s[:, 0])))
    levels = np.stack([s, np.ones_like(s)], axis=1)  # (D, L=2, T): a second level that stands adds nothing
    assert float(TW.floor_penalty(jax.numpy.asarray(levels))) == pytest.approx(pen, rel=1e-12, abs=1e-12)
    g = jax.grad(lambda x: TW.floor_penalty(x))(jax.numpy.asarray(s))
    np.testing.assert_allclose(g, -0.5 * np.ones((3, 2)))


def test_bad_max_drop_is_named_before_the_robot_loads(tmp_path):
    from experiments import tune

    with pytest.raises(SystemExit, match="max_drop: .*--ladder"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--max-drop", "2", "--out", str(tmp_path)])
    for bad in ("0", "-1", "nan", "inf"):
        with pytest.raises(SystemExit, match="max_drop: .*finite and > 0"):
            tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", "0.9", "1.1", "--max-drop", bad,
                       "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="^max_drop"):
        TW.make_objective("toro", [30.0], TW.SMALL_CONFIG._replace(ladder=(0.9, 1.1), max_drop=0.0))
    with pytest.raises(SystemExit, match="guard_levels: .*--max-drop"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", "0.9", "1.1", "--guard-levels", "2",
                   "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="guard_levels: .*integer >= 1"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", "0.9", "1.1", "--max-drop", "2",
                   "--guard-levels", "0", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="^guard_levels"):
        TW.make_objective("toro", [30.0], TW.SMALL_CONFIG._replace(ladder=(0.9, 1.1), max_drop=2.0, guard_levels=1.5))


def test_bad_ladder_is_named_before_the_robot_loads(tmp_path):
    from experiments import tune

    for ladder in (["1.0", "0.9"], ["0", "1"]):
        with pytest.raises(ValueError, match="^ladder"):
            TW.check_ladder(tuple(float(x) for x in ladder))
        with pytest.raises(SystemExit, match="ladder"):
            tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", *ladder, "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="ladder: .*--gradient smoothed"):
        tune.main(["--backend", "mjx-walk", "--ladder", "0.9", "1.1", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="w_worst: .*--ladder"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--w-worst", "2", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="^w_worst: must be finite"):
        TW.make_objective("toro", [30.0], TW.SMALL_CONFIG._replace(ladder=(0.9, 1.1), w_worst=-1.0))
    for bad in ("-1", "nan", "inf"):
        with pytest.raises(SystemExit, match="w_worst: must be finite"):
            tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", "0.9", "1.1", "--w-worst", bad,
                       "--out", str(tmp_path)])


def test_ladder_objective_reads_survival_from_the_rollouts():
    """Three rungs of a forward push on the small setting: 15 and 30 N s stand, 300 N s falls
    and earns partial credit for the time it stood; J and the loss (with the max_drop guard)
    follow ladder_area."""
    cfg = TW.SMALL_CONFIG._replace(ladder=(0.5, 1.0, 10.0), horizon=0.6, max_drop=2.0, guard_levels=2)
    obj = TW.make_objective(load_robot("toro"), [30.0], cfg)
    assert obj.pushes["impulse_ns"] == [15.0, 30.0, 300.0, 28.0, 27.0]  # the guard's: b - max_drop - k N s
    assert obj.pushes["floor"] == [False, False, False, True, True]
    loss, aux = jax.jit(obj.value)(TW.from_params(obj.robot))
    s = np.asarray(aux["survival"])
    assert s[0] == s[1] == 1.0 and 0.0 <= s[2] < cfg.fall_credit, s
    assert bool(aux["fallen"][2]) and not bool(aux["fallen"][0])
    assert float(aux["j_soft"][0]) == pytest.approx(30.0 + 270.0 * s[2], rel=1e-9)
    want = TW.ladder_area(jax.numpy.asarray(s[None]), jax.numpy.asarray([30.0]), cfg.ladder)[1]
    assert float(loss) == pytest.approx(float(want), rel=1e-9)  # the floor push stands: no penalty
    assert float(aux["floor_fallen"][0]) == 0.0 and not np.any(np.asarray(aux["fallen"][3:5]))


def test_init_params_are_checked_before_the_tuner_builds(tmp_path):
    import json

    from experiments import tune

    big = tmp_path / "big.json"
    big.write_text(json.dumps({"params": {"foot_length": 1.0, "foot_width": 0.05, "k_xi": 5.0}}))
    with pytest.raises(SystemExit, match="init_params: the tuned virtual foot 1.000"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--init-params", str(big), "--out", str(tmp_path)])
    r = load_robot("toro")
    p = TW.export_params(TW.from_params(r, **{"foot_length": 0.12, "foot_width": 0.07, "k_xi": 14.0}), r)
    assert p["foot_length"] == pytest.approx(0.12) and p["k_xi"] == pytest.approx(14.0) and p["vel_mix"] == pytest.approx(0.5)


def test_replan_reaches_the_tuners_walk_and_its_result(tmp_path):
    """--replan sets the walk the tuner's rollouts run (not a tuned leaf); the result's params
    carry it, and apply_params (what fig5_polar_sweep --params uses) puts it back."""
    from experiments import tune

    r = load_robot("toro")
    obj = TW.make_objective(r, [30.0], TW.SMALL_CONFIG._replace(replan=1.0))
    assert float(obj.base.gen.replan) == 1.0
    assert float(TW.make_objective(r, [30.0], TW.SMALL_CONFIG).base.gen.replan) == 0.0  # the paper's walk
    p = {**TW.export_params(TW.from_params(r), r), "replan": 0.5}
    assert float(TW.apply_params(obj.base, p).gen.replan) == 0.5
    assert "replan" not in TW.export_params(TW.from_params(r), r)
    with pytest.raises(SystemExit, match=r"replan: must lie in \[0, 1\]"):
        tune.main(["--backend", "mjx-walk", "--replan", "1.5", "--out", str(tmp_path)])


@given(theta=st.lists(st.floats(-60.0, 60.0), min_size=7, max_size=7))
def test_the_replan_leaf_stays_a_share_and_inverts(theta):
    r = load_robot("toro")
    th = dict(zip(TW.NAMES + ("replan",), theta))
    p = TW.export_params(th, r)
    assert 0.0 <= p["replan"] <= 1.0 and math.isfinite(p["replan"])
    back = TW.export_params(TW.with_replan_leaf(TW.from_params(r), 0.3), r)
    assert back["replan"] == pytest.approx(0.3, rel=1e-12)


def test_tune_replan_is_checked_before_the_tuner_builds(tmp_path):
    from experiments import tune

    for bad in ("0", "1.0", "-0.2"):
        with pytest.raises(SystemExit, match=r"tune_replan: .*\(0, 1\)"):
            tune.main(["--backend", "mjx-walk", "--tune-replan", bad, "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="tune_replan: .*--replan"):
        tune.main(["--backend", "mjx-walk", "--tune-replan", "0.5", "--replan", "1", "--out", str(tmp_path)])


@pytest.mark.parametrize("leaf", ["replan", "step_vel_mix", "foot_x"])
def test_jvp_along_the_optional_leaves_matches_central_differences(small_objective, leaf):
    """The re-planning share moves the later footsteps, which the DCM reference of the
    current step already sees (eq. (4)'s backward recursion); the stepping law's velocity
    mix changes the DCM that eq. (22) judges, so the footstep it moves; the virtual foot's
    shift moves the ankle set of eq. (15), so the step the 30 N s push makes: real
    derivatives, checked like the others."""
    obj = small_objective
    if leaf == "foot_x":
        theta = TW.with_foot_shift_leaf(TW.from_params(obj.robot), obj.robot, 0.01)
    else:
        add = {"replan": TW.with_replan_leaf, "step_vel_mix": TW.with_step_vel_mix_leaf}[leaf]
        theta = add(TW.from_params(obj.robot), 0.5)
    chk = TW.directional_check(obj, theta, {leaf: 1.0}, h=1e-4)
    print(chk)
    assert math.isfinite(chk["jvp"]) and abs(chk["jvp"]) > 1e-6, chk
    assert chk["n_smooth"] == chk["n_pushes"] == 1 and chk["rel_err"] < 1e-4, chk


@given(theta=st.lists(st.floats(-60.0, 60.0), min_size=8, max_size=8))
def test_the_step_vel_mix_leaf_stays_a_share_and_inverts(theta):
    r = load_robot("toro")
    th = dict(zip(TW.NAMES + ("replan", "step_vel_mix"), theta))
    p = TW.export_params(th, r)
    assert 0.0 <= p["step_vel_mix"] <= 1.0 and math.isfinite(p["step_vel_mix"])
    assert p["vel_mix"] == pytest.approx(float(1.0 / (1.0 + math.exp(-th["vel_mix"]))), rel=1e-6, abs=1e-30)
    back = TW.export_params(TW.with_step_vel_mix_leaf(TW.from_params(r), 0.58), r)
    assert back["step_vel_mix"] == pytest.approx(0.58, rel=1e-12)
    assert "step_vel_mix" not in TW.export_params(TW.from_params(r), r)  # no leaf: the robot's own


@given(theta=st.lists(st.floats(-60.0, 60.0), min_size=7, max_size=7))
def test_the_foot_shift_leaf_keeps_the_foot_inside_the_sole_and_inverts(theta):
    r = load_robot("toro")
    p = TW.export_params(dict(zip(TW.NAMES + ("foot_x",), theta)), r)
    sole_l = r.defaults["sole"][0]
    assert math.isfinite(p["foot_shift"]) and abs(p["foot_shift"]) < 0.5 * p["foot_length"]  # the ankle inside
    assert p["foot_length"] + 2 * abs(p["foot_shift"]) < sole_l  # the whole foot inside the sole
    th = TW.with_foot_shift_leaf(TW.from_params(r, foot_length=0.13), r, 0.01525)
    back = TW.export_params(th, r)
    assert back["foot_shift"] == pytest.approx(0.01525, rel=1e-9) and back["foot_length"] == pytest.approx(0.13)
    assert "foot_shift" not in TW.export_params(TW.from_params(r), r)  # no leaf: the centred foot


def test_tune_foot_shift_is_checked_before_the_tuner_builds(tmp_path):
    from experiments import tune

    with pytest.raises(SystemExit, match="tune_foot_shift: .*finite"):
        tune.main(["--backend", "mjx-walk", "--tune-foot-shift", "nan", "--out", str(tmp_path)])
    r = load_robot("toro")
    with pytest.raises(ValueError, match="tune_foot_shift: a 10.00 cm virtual foot .* less than 4.50 cm"):
        TW.with_foot_shift_leaf(TW.from_params(r), r, 0.06)
    with pytest.raises(SystemExit, match=r"freeze: \['foot_x'\] are not tuned leaves"):
        tune.main(["--backend", "mjx-walk", "--freeze", "foot_x", "--out", str(tmp_path)])
    init = tmp_path / "init.json"
    init.write_text(json.dumps({"params": {**TW.export_params(TW.from_params(r), r), "foot_shift": 0.01}}))
    with pytest.raises(SystemExit, match="init_params: .*foot_shift; pass --tune-foot-shift 0.01"):
        tune.main(["--backend", "mjx-walk", "--init-params", str(init), "--out", str(tmp_path)])


def test_step_vel_mix_reaches_the_stepping_law_alone():
    """A tuned step_vel_mix sets TscParams.step_vel_mix (the DCM the push-recovery law
    judges) and leaves vel_mix (the tracking law's) as it is; without the leaf a robot
    file's own value stays (the G1's 0)."""
    from dcmjax.sim import mjx_walk_tsc as W

    r = load_robot("toro")
    base = W.default_params(r)
    p = {**TW.export_params(TW.from_params(r), r), "step_vel_mix": 0.58}
    out = TW.apply_params(base, p)
    assert float(out.step_vel_mix) == pytest.approx(0.58) and float(out.vel_mix) == pytest.approx(0.5)
    assert TW.apply_params(base, TW.export_params(TW.from_params(r), r)).step_vel_mix is None


def test_tune_step_vel_mix_is_checked_before_the_tuner_builds(tmp_path):
    from experiments import tune

    for bad in ("0", "1.0", "-0.2", "nan"):
        with pytest.raises(SystemExit, match=r"tune_step_vel_mix: .*\(0, 1\)"):
            tune.main(["--backend", "mjx-walk", "--tune-step-vel-mix", bad, "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="tune_replan: .*--replan fixes it"):
        tune.main(["--backend", "mjx-walk", "--tune-replan", "0.5", "--replan", "0.3", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match=r"freeze: \['step_vel_mix'\] are not tuned leaves"):
        tune.main(["--backend", "mjx-walk", "--freeze", "step_vel_mix", "--out", str(tmp_path)])
    r = load_robot("toro")
    init = tmp_path / "init.json"
    init.write_text(json.dumps({"params": {**TW.export_params(TW.from_params(r), r), "step_vel_mix": 0.6}}))
    with pytest.raises(SystemExit, match="init_params: .*step_vel_mix; pass --tune-step-vel-mix 0.6"):
        tune.main(["--backend", "mjx-walk", "--init-params", str(init), "--out", str(tmp_path)])


def test_combined_objective_is_the_mean_of_its_settings():
    """combine_objectives: the loss is the mean of the settings' losses, per-push aux arrays
    are concatenated in order (the terms still sum to the loss), scalars averaged."""
    import jax.numpy as jnp

    def fake(scale, n_push, ladder=()):
        def value(theta):
            t = theta["k_xi"] * scale * jnp.arange(1.0, n_push + 1)
            return jnp.sum(t), {"terms": t, "fallen": t > 2.0, "robust": jnp.sum(t), "deviation": 0.1 * scale}
        pushes = {"direction_deg": [0.0] * n_push, "impulse_ns": list(range(n_push)), "small": [False] * n_push}
        return TW.WalkObjective(value, None, None, TW.SMALL_CONFIG._replace(ladder=ladder), pushes, jnp.float32)

    a, b = fake(1.0, 2), fake(3.0, 3)
    c = TW.combine_objectives([a, b])
    theta = {"k_xi": jnp.asarray(0.5)}
    loss, aux = c.value(theta)
    (la, xa), (lb, xb) = a.value(theta), b.value(theta)
    np.testing.assert_allclose(loss, (la + lb) / 2)
    np.testing.assert_allclose(np.sum(aux["terms"]), loss, rtol=1e-6)
    np.testing.assert_array_equal(aux["fallen"], np.concatenate([xa["fallen"], xb["fallen"]]))
    np.testing.assert_allclose(aux["deviation"], 0.2)
    assert c.pushes["setting"] == [0, 0, 1, 1, 1] and c.pushes["impulse_ns"] == [0, 1, 0, 1, 2]
    assert TW.combine_objectives([a]) is a
    with pytest.raises(ValueError, match="objectives: every setting needs the same ladder"):
        TW.combine_objectives([a, fake(1.0, 2, ladder=(1.0, 1.2))])
    with pytest.raises(ValueError, match="objectives: at least one"):
        TW.combine_objectives([])


def test_aux_settings_reach_their_walk_and_are_checked(tmp_path):
    """--aux-setting T_SS T_DS PUSH_TIME adds that walk's objective (its gait reaches the
    rollouts' parameters); a missing boundary, a bad setting or the held-out one is named."""
    from experiments import tune

    r = load_robot("toro")
    obj = TW.make_objective(r, [30.0], TW.SMALL_CONFIG._replace(t_ss=0.6, t_ds=0.15))
    assert float(obj.base.gen.gait.t_ss) == pytest.approx(0.6) and float(obj.base.gen.gait.t_ds) == pytest.approx(0.15)
    base = ["--backend", "mjx-walk", "--gradient", "smoothed", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="aux_boundary: one walking Fig. 5 results.json per --aux-setting"):
        tune.main(base + ["--aux-setting", "0.6", "0.15", "0.15"])
    with pytest.raises(SystemExit, match="aux_setting: .*is the held-out setting"):
        tune.main(base + ["--aux-setting", "0.7", "0.2", "0.25", "--aux-boundary", "x.json"])
    with pytest.raises(SystemExit, match="aux_setting: T_SS > 0"):
        tune.main(base + ["--aux-setting", "0.6", "0.15", "0.7", "--aux-boundary", "x.json"])
    with pytest.raises(SystemExit, match="aux_boundary: no file"):
        tune.main(base + ["--aux-setting", "0.6", "0.15", "0.15", "--aux-boundary", str(tmp_path / "none.json")])


def test_deterministic_reaches_the_validation_sweeps(monkeypatch):
    """--deterministic: the tuner's validation sweeps run with it too (their fingerprint then
    differs from a plain sweep's, so neither resumes from the other)."""
    from types import SimpleNamespace

    from experiments import fig5_polar_sweep, tune_mjx_walk

    seen = []
    monkeypatch.setattr(fig5_polar_sweep, "main", lambda argv: seen.append(argv) or
                        {"directions_deg": [0.0], "max_push_ns": {"ankle+step": [1.0]}})
    base = dict(robot="toro", mjcf=None, validate_refine=None, replan=None)
    tune_mjx_walk.validation_sweep(SimpleNamespace(**base, deterministic=True), None, "out", 4)
    tune_mjx_walk.validation_sweep(SimpleNamespace(**base, deterministic=False), None, "out", 4)
    assert "--deterministic" in seen[0] and "--deterministic" not in seen[1]


def test_frozen_leaves_stay_and_the_others_are_tuned(tmp_path):
    """freeze: the held leaves keep their start values through the optax loop, the free ones
    move (a quadratic stand-in for the walking loss, on toro's parameter map), the log and
    the returned theta carry every leaf; bad names are named before the robot loads."""
    import jax.numpy as jnp

    from experiments import tune

    r = load_robot("toro")
    target = {k: 0.3 * (i + 1) for i, k in enumerate(TW.NAMES)}

    def value(theta):
        loss = sum(jnp.square(theta[k] - target[k]) for k in TW.NAMES)
        return loss, {"robust": loss, "deviation": 0.0 * loss, "fallen": jnp.zeros(1, bool)}

    obj = TW.WalkObjective(value, r, None, TW.SMALL_CONFIG, {}, jnp.float64)
    theta0 = TW.from_params(r)
    frozen, free = TW.freeze(obj, theta0, ("sw_frac", "vel_mix"))
    assert set(free) == set(TW.NAMES) - {"sw_frac", "vel_mix"}

    def vg(th):
        (loss, aux), g = jax.value_and_grad(frozen.value, has_aux=True)(th)
        return loss, g, aux

    theta, log = TW.tune(frozen, free, steps=30, lr=0.2, progress=False, vg=vg)
    assert set(theta) == set(TW.NAMES) and all(set(TW.NAMES) <= set(e["theta"]) for e in log)
    for k in ("sw_frac", "vel_mix"):
        assert float(theta[k]) == theta0[k] and all(e["theta"][k] == pytest.approx(theta0[k]) for e in log), k
    for k in free:
        assert abs(float(theta[k]) - target[k]) < abs(theta0[k] - target[k]), k
    p0 = TW.export_params(theta0, r)
    assert all(e["sw_frac"] == pytest.approx(p0["sw_frac"]) for e in log)
    with pytest.raises(ValueError, match="^freeze: every leaf"):
        TW.freeze(frozen, free, tuple(free))
    base = ["--backend", "mjx-walk", "--gradient", "smoothed", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match=r"freeze: \['swing'\] are not tuned leaves"):
        tune.main(base + ["--freeze", "swing"])
    with pytest.raises(SystemExit, match=r"freeze: \['replan'\] are not tuned leaves"):
        tune.main(base + ["--freeze", "replan"])  # only a leaf with --tune-replan
    with pytest.raises(SystemExit, match="freeze: a leaf is named twice"):
        tune.main(base + ["--freeze", "k_xi", "k_xi"])


def test_ensemble_validation_reads_medians_over_push_times(monkeypatch, tmp_path):
    """--validate-ensemble K DT: K push times DT apart around the setting's (checked: in the
    single support), read as one push-phase map, compared by each direction's median."""
    from types import SimpleNamespace

    from experiments import push_phase_map, tune, tune_mjx_walk as TM

    assert TM.ensemble_times(0.05, 5, 0.003, 0.5) == [0.044, 0.047, 0.05, 0.053, 0.056]
    assert TM.ensemble_times(0.25, 2, 0.01, 0.7) == [0.245, 0.255]
    for k, dt in ((1, 0.01), (2.5, 0.01), (3, 0.0), (3, float("nan"))):
        with pytest.raises(ValueError, match="^validate_ensemble: K >= 2"):
            TM.ensemble_times(0.05, k, dt, 0.5)
    with pytest.raises(ValueError, match=r"^validate_ensemble: the push times .* single support \[0, 0.5\)"):
        TM.ensemble_times(0.05, 3, 0.1, 0.5)
    before = {"directions_deg": [0.0, 180.0], "ankle+step": [[10.0, 20.0], [12.0, 30.0], [11.0, 10.0]]}
    after = {"directions_deg": [0.0, 180.0], "ankle+step": [[13.0, 20.0], [9.0, 26.0], [12.0, 22.0]]}
    e = TM.compare_ensemble(before, after, [0.04, 0.05, 0.06])
    assert e["before"]["ankle+step"] == [11.0, 20.0] and e["after"]["ankle+step"] == [12.0, 22.0]  # medians
    assert e["worst_change_ns"] == 1.0 and e["area_ratio"] == pytest.approx((144 + 484) / (121 + 400))
    assert e["per_time"]["area_ratio"][0] == pytest.approx((169 + 400) / (100 + 400))
    seen = []
    monkeypatch.setattr(push_phase_map, "main", lambda argv: seen.append(argv) or
                        {"directions_deg": [0.0], "max_push_ns": {"ankle+step": [[1.0], [2.0]]}})
    ns = SimpleNamespace(robot="toro", mjcf=None, validate_refine="full", replan=None, deterministic=True)
    got = TM.ensemble_sweep(ns, "r.json", "out", 4, [0.245, 0.255], ["--t-ss", "0.7", "--t-ds", "0.2"])
    assert got["ankle+step"] == [[1.0], [2.0]]
    argv = seen[0]
    assert argv[argv.index("--push-times") + 1] == "0.245,0.255" and "--push-time" not in argv
    for opt, val in (("--t-ss", "0.7"), ("--params", "r.json"), ("--refine", "full"), ("--directions", "4")):
        assert argv[argv.index(opt) + 1] == val, opt
    assert "--deterministic" in argv
    base = ["--backend", "mjx-walk", "--gradient", "smoothed", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="validate_ensemble: K >= 2"):
        tune.main(base + ["--validate-ensemble", "1", "0.003"])
    with pytest.raises(SystemExit, match="validate_ensemble: the push times"):  # the held-out gait's 0.25 s + 0.45 s
        tune.main(base + ["--validate-ensemble", "3", "0.45"])


def test_push_jitter_runs_each_boundary_push_at_every_offset(tmp_path):
    """push_jitter: every boundary push runs at each push start offset (the fall times follow
    the push times), J is the mean over the offsets of each one's J, and offsets that leave
    the single support are named; --push-jitter K DT is checked before the robot loads."""
    from experiments import tune

    assert TW.jitter_offsets(3, 0.004) == (-0.004, 0.0, 0.004)
    cfg = TW.SMALL_CONFIG._replace(ladder=(1.0, 10.0), horizon=0.6, push_jitter=(-0.03, 0.03))
    obj = TW.make_objective(load_robot("toro"), [30.0], cfg)
    assert obj.pushes["impulse_ns"] == [30.0, 30.0, 300.0, 300.0]
    assert obj.pushes["push_offset_s"] == [-0.03, 0.03, -0.03, 0.03]
    loss, aux = jax.jit(obj.value)(TW.from_params(obj.robot))
    s, t_fall = np.asarray(aux["survival"]), np.asarray(aux["t_fall"])
    assert s[0] == s[1] == 1.0 and bool(aux["fallen"][2]) and bool(aux["fallen"][3]), (s, aux["fallen"])
    assert t_fall[3] > t_fall[2]  # the later push, the later fall
    assert float(aux["j_soft"][0]) == pytest.approx(30.0 + 270.0 * (s[2] + s[3]) / 2, rel=1e-6)
    with pytest.raises(ValueError, match=r"^push_jitter: the push times .* single support"):
        TW.make_objective("toro", [30.0], cfg._replace(push_jitter=(-0.1, 0.1)))
    for k, dt in ((1, 0.01), (3, -0.01), (2.5, 0.01)):
        with pytest.raises(ValueError, match="^push_jitter: K >= 2"):
            TW.jitter_offsets(k, dt)
    with pytest.raises(SystemExit, match="push_jitter: K >= 2"):
        tune.main(["--backend", "mjx-walk", "--gradient", "smoothed", "--push-jitter", "1", "0.01", "--out", str(tmp_path)])


@given(s=st.lists(st.floats(0.0, 1.0), min_size=12, max_size=12))
def test_ladder_area_over_push_times_is_the_mean_of_each_times(s):
    """(D, K, T) survival: J is the mean over T of each time's (D, K) J; T = 1 is the (D, K) case."""
    jnp = jax.numpy
    surv = jnp.asarray(np.reshape(s, (2, 3, 2)))
    b, ladder = jnp.asarray([20.0, 35.0]), (0.8, 1.0, 1.2)
    j, _ = TW.ladder_area(surv, b, ladder)
    per_time = [TW.ladder_area(surv[:, :, t], b, ladder)[0] for t in range(2)]
    np.testing.assert_allclose(j, (per_time[0] + per_time[1]) / 2, rtol=1e-12)
    np.testing.assert_array_equal(TW.ladder_area(surv[:, :, :1], b, ladder)[0], per_time[0])


def guarded_stand_in(start_fall: bool = False):
    """A guarded walking objective for the step choice, no rollouts: the loss falls as k_xi
    grows; direction 0's floor push falls past k_xi = 0.3, and with ``start_fall`` a second
    direction's falls at every k_xi (a fall the start already has). Returns (objective,
    its free leaves (k_xi, from 0), value_and_grad)."""
    import jax.numpy as jnp

    r = load_robot("toro")

    def value(theta):
        loss = -theta["k_xi"]
        fall = (theta["k_xi"] > 0.3).astype(jnp.float64)[None]
        if start_fall:
            fall = jnp.concatenate([fall, jnp.ones_like(fall)])
        return loss, {"robust": loss, "deviation": 0.0 * loss, "fallen": fall > 0, "j_soft": jnp.ones(fall.shape),
                      "floor_fallen": fall}

    cfg = TW.SMALL_CONFIG._replace(ladder=(0.9, 1.1), max_drop=2.0)
    obj = TW.WalkObjective(value, r, None, cfg, {}, jnp.float64)
    theta0 = {k: (0.0 if k == "k_xi" else v) for k, v in TW.from_params(r).items()}
    obj, free = TW.freeze(obj, theta0, tuple(k for k in TW.NAMES if k != "k_xi"))

    def vg(th):
        (loss, aux), g = jax.value_and_grad(obj.value, has_aux=True)(th)
        return loss, g, aux

    return obj, free, vg


def test_guarded_tune_returns_the_best_step_whose_floor_pushes_stand():
    """With max_drop, tune() ranks the steps by (floor falls, loss): a stand-in loss that
    keeps falling as k_xi grows, whose floor push falls past k_xi = 0.3, gets back the best
    step at or below 0.3, not the lowest loss; the log carries the guard's counts."""
    obj, free, vg = guarded_stand_in()
    theta, log = TW.tune(obj, free, steps=8, lr=0.1, progress=False, vg=vg)
    kept = [e for e in log if e["floor_falls"] == 0]
    assert kept and len(kept) < len(log) and all(e["theta"]["k_xi"] <= 0.3 for e in kept)
    assert float(theta["k_xi"]) == pytest.approx(max(e["theta"]["k_xi"] for e in kept))
    assert min(e["loss"] for e in log) < min(e["loss"] for e in kept)


def test_finish_chooses_the_logged_step_tune_would_return(tmp_path):
    """A killed run's checkpoint: best_logged picks, among the logged entries alone, the one
    tune() returns (the guard's (floor falls, loss) order), and on tune()'s whole log the
    theta tune() returned; --finish without a checkpoint, or with another configuration's,
    is named."""
    import json

    from experiments import tune

    obj, free, vg = guarded_stand_in()
    docs = []
    theta, log = TW.tune(obj, free, steps=8, lr=0.1, progress=False, vg=vg,
                         checkpoint=lambda d: docs.append(json.loads(json.dumps(d))))  # as written to disk
    k, th = TW.best_logged(obj, log)
    assert th == log[k]["theta"] and th["k_xi"] == pytest.approx(float(theta["k_xi"]))
    ckpt = docs[-1]["log"]  # the entries a kill after the last step leaves (no final entry)
    assert len(ckpt) == len(log) - 1
    k, th = TW.best_logged(obj, ckpt)
    rank = [(e["floor_falls"], e["loss"]) for e in ckpt]
    assert rank[k] == min(rank) and ckpt[k]["floor_falls"] == 0 and th["k_xi"] <= 0.3
    with pytest.raises(ValueError, match="^log: no logged step"):
        TW.best_logged(obj, [])
    base = ["--backend", "mjx-walk", "--gradient", "smoothed", "--finish", "--no-progress", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="finish: no checkpoint.json in"):
        tune.main(base)
    json.dump({"key": {"robot": "another"}, "log": ckpt}, open(tmp_path / "checkpoint.json", "w"))
    with pytest.raises(SystemExit, match="finish: .* another configuration"):
        tune.main(base)


def test_every_optional_leaf_has_its_option_and_sets_its_parameter():
    """The registry the tuner's CLI reads: each optional leaf's field is an option of
    ``experiments.tune``, its start check names that field, and adding the leaf makes
    ``to_params`` return its parameter at the start value."""
    from experiments import tune

    r = load_robot("toro")
    args = tune.parse([])
    starts = {"replan": 0.3, "step_vel_mix": 0.58, "foot_x": 0.01}
    assert set(TW.OPTIONAL_LEAVES) == set(starts)
    for name, leaf in TW.OPTIONAL_LEAVES.items():
        assert hasattr(args, leaf.field) and getattr(args, leaf.field) is None, leaf.field
        with pytest.raises(ValueError, match=leaf.field):
            leaf.check(float("nan"))
        theta = leaf.add(TW.from_params(r), r, starts[name])
        assert set(theta) == set(TW.NAMES) | {name}
        assert TW.export_params(theta, r)[leaf.param] == pytest.approx(starts[name], rel=1e-9)
