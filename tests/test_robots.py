"""Robot files (dcmjax.robots): the schema's checks, the derivations, and the Unitree G1
(a public model this project did not write) standing and walking on the same controller."""

import os

import numpy as np
import pytest

pytest.importorskip("mujoco.mjx")

from dcmjax.robots import load_robot, read_robot_file  # noqa: E402

G1_XML = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "shared", "robots", "unitree_g1",
                                      "g1.xml"))
needs_g1 = pytest.mark.skipif(not os.path.isfile(G1_XML), reason="the shared G1 model is not in this checkout")

SIX = dict(mjcf=G1_XML, keyframe="knees_bent", root_body="pelvis", torso_body="torso_link", left_sole="left_foot",
           right_sole="right_foot")


def write(tmp_path, body: dict | str, name="robot.toml"):
    text = body if isinstance(body, str) else "\n".join(
        f"{k} = {v!r}".replace("'", '"') if not isinstance(v, (int, float)) else f"{k} = {v}" for k, v in body.items())
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@needs_g1
def test_a_file_with_only_the_six_keys_loads(tmp_path):
    r = load_robot(write(tmp_path, SIX))
    assert r.name == "robot" and r.mj.nu == 29 and 33.0 < r.mass < 33.7
    assert [int(m.sum()) for m in r.leg_mask] == [6, 6]  # hip x3, knee, ankle x2 per leg
    assert not (r.leg_mask[0] & r.leg_mask[1]).any()
    np.testing.assert_allclose(r.sole_half, [[0.09, 0.03], [0.09, 0.03]])
    # position actuators became torque motors with the joints' actuatorfrcrange as limits
    assert np.all(r.mj.actuator_biastype == 0) and np.all(r.mj.actuator_gainprm[:, 0] == 1.0)
    hip_pitch = r.mj.actuator("left_hip_pitch_joint").id
    assert (r.ctrl_lo[hip_pitch], r.ctrl_hi[hip_pitch]) == (-88.0, 88.0)
    assert r.hold_kp[r.mj.actuator("waist_yaw_joint").id] == 75.0  # the servo's own gain holds the waist
    assert len(r.fall_geoms) == 0  # feet-only floor contacts: falls by height and tilt
    df = r.defaults
    assert 0.6 < df["com_height"] < 0.72 and df["virtual_foot"][1] < 0.06
    assert df["controller"]["mu"] == pytest.approx(0.7 * 0.6)  # 0.7 of the soles' friction
    assert 0.2 < df["nominal_width"] < 0.26 and df["min_step_width"] < df["nominal_width"]


def test_toro_is_the_package_default():
    r = load_robot()
    assert r.name == "toro" and r.mass == pytest.approx(76.0) and r.mj.nu == 12
    assert r.defaults["virtual_foot"] == (0.10, 0.06) and r.defaults["sole"] == pytest.approx((0.19, 0.095))
    assert len(r.fall_geoms) == 4  # pelvis, torso, knees vs floor
    assert r.describe()["sha256"] == load_robot("toro").sha256


BAD = [
    ("missing", {k: v for k, v in SIX.items() if k != "torso_body"}, "torso_body"),
    ("unknown", {**SIX, "wheel_radius": 0.1}, "wheel_radius"),
    ("no file", {**SIX, "mjcf": "does/not/exist.xml"}, "mjcf"),
    ("bad keyframe", {**SIX, "keyframe": "crouch"}, "keyframe"),
    ("bad root", {**SIX, "root_body": "base_link"}, "root_body"),
    ("bad torso", {**SIX, "torso_body": "chest"}, "torso_body"),
    ("bad sole", {**SIX, "left_sole": "left_toe"}, "left_sole"),
    ("not a box", {**SIX, "left_sole": "left_thigh"}, "left_sole"),
    ("same soles", {**SIX, "right_sole": "left_foot"}, "right_sole"),
    ("zero timestep", {**SIX, "timestep": 0.0}, "timestep"),
    ("negative timestep", {**SIX, "timestep": -0.002}, "timestep"),
    ("root without free joint", {**SIX, "root_body": "torso_link"}, "root_body"),
    ("virtual foot too big", {**SIX, "virtual_foot": [0.3, 0.06]}, "virtual_foot"),
    ("non-numeric", {**SIX, "t_ss": "half"}, "t_ss"),
]


@needs_g1
@pytest.mark.parametrize("case, body, key", BAD, ids=[b[0] for b in BAD])
def test_bad_robot_files_name_the_key(tmp_path, case, body, key):
    with pytest.raises(ValueError, match=rf"^{key}\b"):
        load_robot(write(tmp_path, body))


def test_bad_toml_and_missing_file(tmp_path):
    with pytest.raises(ValueError, match="^robot"):
        read_robot_file(str(tmp_path / "nope.toml"))
    with pytest.raises(ValueError, match="^robot"):
        read_robot_file(write(tmp_path, "mjcf = \n"))


@needs_g1
def test_packaged_g1_file_finds_the_model_on_the_search_path(monkeypatch):
    monkeypatch.delenv("DCMJAX_MODEL_PATH", raising=False)
    with pytest.raises(ValueError, match="^mjcf"):
        read_robot_file("unitree_g1")
    monkeypatch.setenv("DCMJAX_MODEL_PATH", os.path.dirname(os.path.dirname(G1_XML)))
    assert read_robot_file("unitree_g1").mjcf == G1_XML
    assert read_robot_file("unitree_g1", mjcf=G1_XML).mjcf == G1_XML


@needs_g1
def test_step_vel_mix_follows_vel_mix_unless_set(tmp_path):
    """The stepping law's DCM mix: the tracking's unless a robot file or the caller sets it
    (the packaged G1 file sets 0, see its comment); unset, it follows any vel_mix, traced
    (a tuner's) included."""
    from dcmjax.sim.mjx_walk_tsc import default_params

    p = default_params(load_robot("toro"))
    assert p.step_vel_mix is None and p.vel_mix == 0.5
    assert default_params(load_robot("toro"), vel_mix=0.3, step_vel_mix=0.1).step_vel_mix == 0.1
    assert default_params(load_robot("unitree_g1", mjcf=G1_XML)).step_vel_mix == 0.0
    own = write(tmp_path, "\n".join(f'{k} = "{v}"' for k, v in SIX.items()) + "\n[controller]\nvel_mix = 0.7\n")
    assert default_params(load_robot(own)).step_vel_mix is None
    # tuned parameters (dcmjax.tune_walk.apply_params): the G1's own setting stays
    from dcmjax.tune_walk import apply_params

    tuned = dict(foot_length=0.08, foot_width=0.03, k_xi=4.0, vel_mix=0.3)
    assert apply_params(default_params(load_robot("toro")), tuned).step_vel_mix is None
    g1 = apply_params(default_params(load_robot("unitree_g1", mjcf=G1_XML)), tuned)
    assert float(g1.vel_mix) == 0.3 and float(g1.step_vel_mix) == 0.0


WAIST_MJCF = """
<mujoco model="waist biped">
  <option timestep="0.002"/>
  <default><joint damping="1" armature="0.02" range="-1.5 1.5"/><geom contype="0" conaffinity="0"/><motor ctrlrange="-100 100"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="trunk" pos="0 0 1.0">
      <freejoint/>
      <geom type="box" size="0.08 0.12 0.15" pos="0 0 0.1" mass="15"/>
      <body name="hips" pos="0 0 -0.1">
        <joint name="waist_pitch" axis="0 1 0"/>
        <geom type="box" size="0.05 0.1 0.04" mass="4"/>
        LEGS
      </body>
    </body>
  </worldbody>
  <contact>FEET</contact>
  <actuator>MOTORS</actuator>
  <keyframe><key name="stand" qpos="0 0 1.0 1 0 0 0 0 JOINTS"/></keyframe>
</mujoco>
"""


def waist_biped_xml():
    legs, motors, feet, joints = [], [], [], []
    for side, y in (("l", 0.1), ("r", -0.1)):
        names = [f"{side}_hip_{a}" for a in ("roll", "yaw", "pitch")] + [f"{side}_knee", f"{side}_ankle_p", f"{side}_ankle_r"]
        axes = ["1 0 0", "0 0 1", "0 1 0", "0 1 0", "0 1 0", "1 0 0"]
        legs.append(f'''<body name="{side}_thigh" pos="0 {y} -0.05">
          <joint name="{names[0]}" axis="{axes[0]}"/><joint name="{names[1]}" axis="{axes[1]}"/>
          <joint name="{names[2]}" axis="{axes[2]}"/>
          <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.04" mass="4"/>
          <body name="{side}_shank" pos="0 0 -0.4">
            <joint name="{names[3]}" axis="{axes[3]}"/>
            <geom type="capsule" fromto="0 0 0 0 0 -0.4" size="0.035" mass="3"/>
            <body name="{side}_foot" pos="0 0 -0.4">
              <joint name="{names[4]}" axis="{axes[4]}"/><joint name="{names[5]}" axis="{axes[5]}"/>
              <geom name="{side}_sole" type="box" size="0.1 0.05 0.02" pos="0.02 0 -0.03" mass="1"/>
            </body>
          </body>
        </body>''')
        motors += [f'<motor name="{n}_motor" joint="{n}" gear="1"/>' for n in names]
        feet.append(f'<pair geom1="floor" geom2="{side}_sole"/>')
        joints += ["0"] * 6
    motors.append('<motor name="waist_pitch_motor" joint="waist_pitch"/>')
    return (WAIST_MJCF.replace("LEGS", "\n".join(legs)).replace("MOTORS", "".join(motors))
            .replace("FEET", "".join(feet)).replace("JOINTS", " ".join(joints)))


def test_a_scene_that_includes_the_robot_loads_and_its_hash_covers_the_include(tmp_path):
    """The Menagerie layout: scene.xml (floor) includes the robot's XML; the robot loads
    from the scene, and editing the included file changes the robot's hash."""
    from dcmjax.robots import read_robot_file
    from dcmjax.robots.spec import model_files

    body = waist_biped_xml()
    robot_xml = body.replace('<geom name="floor" type="plane" size="5 5 0.1"/>', "")
    (tmp_path / "parts").mkdir()
    (tmp_path / "parts" / "biped.xml").write_text(robot_xml)
    (tmp_path / "scene.xml").write_text('<mujoco model="scene"><include file="parts/biped.xml"/>'
                                        '<worldbody><geom name="floor" type="plane" size="5 5 0.1"/></worldbody></mujoco>')
    rf = write(tmp_path, dict(mjcf="scene.xml", keyframe="stand", root_body="trunk", torso_body="trunk",
                              left_sole="l_sole", right_sole="r_sole"))
    assert model_files(str(tmp_path / "scene.xml")) == [str(tmp_path / "scene.xml"), str(tmp_path / "parts" / "biped.xml")]
    r = load_robot(rf)
    assert r.mj.nu == 13 and r.floor_mask.sum() == 1
    before = read_robot_file(rf).sha256
    (tmp_path / "parts" / "biped.xml").write_text(robot_xml.replace('mass="15"', 'mass="16"'))
    assert read_robot_file(rf).sha256 != before


@pytest.mark.parametrize("kind, kp, kd", [("position", 200.0, 4.0), ("velocity", 100.0 / 0.2, 20.0)])
def test_servo_gains_become_the_hold_gains(tmp_path, kind, kp, kd):
    """Position servos (bias -kp q - kv qdot) hold at their kp / kv, velocity servos (bias
    -kv qdot, no stiffness) at their kv with the default stiffness; both become torque
    motors limited by their force range."""
    attrs = 'kp="200" kv="4"' if kind == "position" else 'kv="20"'
    xml = waist_biped_xml().replace('<motor ctrlrange="-100 100"/>', f'<{kind} {attrs} forcerange="-100 100"/>')
    (tmp_path / "biped.xml").write_text(xml.replace("<motor name=", f"<{kind} name="))
    r = load_robot(write(tmp_path, dict(mjcf="biped.xml", keyframe="stand", root_body="trunk", torso_body="trunk",
                                        left_sole="l_sole", right_sole="r_sole")))
    np.testing.assert_allclose(r.hold_kp, kp)
    np.testing.assert_allclose(r.hold_kd, kd)
    np.testing.assert_allclose(r.ctrl_hi, 100.0)
    assert np.all(r.mj.actuator_biastype == 0) and np.allclose(r.mj.actuator_gainprm[:, 0], 1.0)
    if kind == "velocity":  # no force range: kv x the largest speed command, 20 x 4 rad/s
        bare = xml.replace(f'<{kind} {attrs} forcerange="-100 100"/>', f'<{kind} {attrs} ctrlrange="-4 4"/>')
        (tmp_path / "biped.xml").write_text(bare.replace("<motor name=", f"<{kind} name="))
        r = load_robot(str(tmp_path / "robot.toml"))
        np.testing.assert_allclose(r.ctrl_hi, 80.0)


def test_a_waist_on_both_leg_chains_is_shared(tmp_path):
    """Legs hung from a hip body below a waist joint, root at the trunk: the waist lies on
    both legs' chains; it gets both feet's stance terms and the hold gains, and the
    standing controller's torques are finite and hold the weight."""
    import jax
    from dcmjax.sim.mjx_humanoid import standing_params

    (tmp_path / "biped.xml").write_text(waist_biped_xml())
    r = load_robot(write(tmp_path, dict(mjcf="biped.xml", keyframe="stand", root_body="trunk", torso_body="trunk",
                                        left_sole="l_sole", right_sole="r_sole")))
    waist = r.mj.actuator("waist_pitch_motor").id
    assert r.mj.nu == 13 and r.leg_mask[:, waist].all()  # on both chains
    assert [int(m.sum()) for m in r.leg_mask] == [7, 7]
    assert r.hold_kp[waist] == pytest.approx(100.0 / 0.2)  # no servo gain: limit / 0.2 rad
    from dcmjax.sim.common import Push
    from dcmjax.sim.mjx_humanoid import batched_rollout, stack_params

    # it stands 1 s, and recovers a small push, on the standing controller
    f = batched_rollout(r, 500)
    res = jax.tree_util.tree_map(np.asarray, f(stack_params([standing_params(r, push=Push(np.pi, p, 0.2, 0.1))
                                                             for p in (0.0, 3.0)])))
    assert not res.fallen.any() and res.recovered.all(), res
    assert res.max_xi_error[1] > res.max_xi_error[0] + 0.01  # 3 N s on 35 kg: ~2.4 cm of DCM
@pytest.fixture(scope="module")
def g1():
    if not os.path.isfile(G1_XML):
        pytest.skip("the shared G1 model is not in this checkout")
    return load_robot("unitree_g1", mjcf=G1_XML)


@needs_g1
def test_g1_stands_2s_and_walks_4_steps(g1):
    import jax

    from dcmjax.sim import mjx_walk_tsc as W

    d0, feet, p = W.walk_setup(g1, 4)
    n = W.walk_ticks(g1, p.gen.gait, 4, extra=2.0)  # then 2 s standing
    res, tr, _ = W.walk_rollout(n, 4, robot=g1, record=True)
    res, tr = jax.tree_util.tree_map(np.asarray, (res, tr))
    assert not res.fallen, res.t_fall
    assert res.xi_err_rms < 0.02 and res.slip_max < 0.005, (res.xi_err_rms, res.slip_max)
    stand = tr.t > tr.t[-1] - 2.0  # the last 2 s: standing on both feet after the closing step
    assert np.all(tr.kind[stand] != 1) and np.all(~tr.fallen[stand])
    assert res.final_xi_error < 0.01
    # the feet really went forward: the last footstep lies 4-5 steps ahead
    x_end = tr.feet[-1, :, 0].max() - tr.feet[0, :, 0].max()
    assert x_end > 3 * g1.defaults["step_length"], x_end


@pytest.mark.parametrize("argv, key", [
    (["--backend", "lip", "--virtual-foot", "0.3", "0.06"], "virtual_foot"),
    (["--backend", "mjx", "--virtual-foot", "0.3", "0.06"], "virtual_foot"),
    (["--backend", "lip", "--t-ss", "-1"], "t_ss"),
    (["--backend", "mjx", "--t-ds", "0"], "t_ds"),
    (["--backend", "mjx", "--robot", "no_such_robot"], "robot"),
])
def test_sweep_cli_refuses_bad_settings_by_name(argv, key, tmp_path):
    """Checked before any rollout is compiled: the message names the option."""
    from experiments import fig5_polar_sweep

    with pytest.raises(SystemExit) as e:
        fig5_polar_sweep.main(argv + ["--directions", "2", "--out", str(tmp_path), "--no-progress"])
    assert str(e.value).startswith(f"error: {key}"), e.value
