"""The walking-humanoid tuner (dcmjax.tune_walk): the parameter map, and forward-mode
gradients through the walking MJX rollout against central finite differences (float64)."""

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


def test_lip_tuner_refuses_a_robot_it_would_ignore(capsys):
    """The LIP tuner's objective is the paper's (toro's) setting: another robot is refused,
    naming the option, instead of being tuned as toro."""
    from experiments import tune

    with pytest.raises(SystemExit, match="robot: the LIP tuner tunes the paper's setting"):
        tune.main(["--backend", "lip", "--robot", "unitree_g1", "--out", "/nonexistent"])
