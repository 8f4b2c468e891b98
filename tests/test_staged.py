"""The staged rollout plan (dcmjax.sim.staged): mjx.step cut into stages, the state packed,
and the staged walking sweep against the scan."""

import json
import os
import subprocess
import sys
import textwrap

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dcmjax.sim import staged

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

PENDULUM = """
<mujoco>
  <option integrator="implicitfast" timestep="0.005"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.3"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.03" mass="1" contype="0" conaffinity="0"/>
      <site name="tip" pos="0.4 0 0"/>
    </body>
  </worldbody>
  <actuator><motor joint="hinge"/></actuator>
  <sensor><framepos objtype="site" objname="tip"/><jointvel joint="hinge"/></sensor>
</mujoco>
"""


def _models():
    import mujoco
    from mujoco import mjx

    from dcmjax.robots import load_robot

    toro = load_robot("toro")
    pend = mujoco.MjModel.from_xml_string(PENDULUM)
    return {"toro": (toro.mj, toro.mx), "pendulum": (pend, mjx.put_model(pend))}


@pytest.mark.parametrize("name", ["toro", "pendulum"])
def test_physics_stages_compose_to_mjx_step(name):
    """The stages, each jitted on its own, give mjx.step's next state: toro (contacts, the
    Newton solver, Euler) and a pendulum (no constraint rows, sensors, implicitfast)."""
    import mujoco
    from mujoco import mjx

    mj, mx = _models()[name]
    rng = np.random.default_rng(3)
    d = mujoco.MjData(mj)
    if mj.nkey:
        mujoco.mj_resetDataKeyframe(mj, d, 0)
    d.qvel[:] = 0.3 * rng.standard_normal(mj.nv)
    d.ctrl[:] = 0.5 * rng.standard_normal(mj.nu)
    dx = mjx.put_data(mj, d)
    stages = staged.physics_stages(mx)
    assert len(stages) == 5
    want = jax.jit(lambda x: mjx.step(mx, x))(dx)
    got = dx
    for f in stages:
        got = jax.jit(f)(got)
    for field in ("qpos", "qvel", "qacc", "sensordata", "qfrc_constraint", "time"):
        np.testing.assert_allclose(np.asarray(getattr(got, field)), np.asarray(getattr(want, field)),
                                   rtol=2e-5, atol=2e-5, err_msg=field)


dtypes = st.sampled_from([np.float32, np.int32, np.bool_])
shapes = st.lists(st.integers(0, 3), min_size=0, max_size=3).map(tuple)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(shapes, dtypes), min_size=1, max_size=6), st.integers(0, 2**31 - 1))
def test_packer_round_trips_any_tree(leaves, seed):
    rng = np.random.default_rng(seed)
    tree = {f"x{i}": (rng.standard_normal(s) * 5).astype(t) for i, (s, t) in enumerate(leaves)}
    packer = staged.Packer(tree)
    flat = packer.pack(tree, np)
    assert {k: v.shape for k, v in flat.items()} == {k: (n,) for k, n in packer.sizes.items()}
    back = packer.unpack({k: jnp.asarray(v) for k, v in flat.items()})
    for k in tree:
        assert back[k].dtype == tree[k].dtype and back[k].shape == tree[k].shape
        np.testing.assert_array_equal(np.asarray(back[k]), tree[k])


def test_packer_names_what_does_not_fit_its_layout():
    packer = staged.Packer({"a": np.zeros(3, np.float32)})
    with pytest.raises(ValueError, match="tree"):
        packer.pack({"b": np.zeros(3, np.float32)}, np)
    with pytest.raises(ValueError, match=r"\(4,\)"):
        packer.pack({"a": np.zeros(4, np.float32)}, np)


def test_rows_agree_within_each_leafs_scale():
    """The prefix check: each floating leaf within rtol x its first row's largest finite
    magnitude, non-finite entries and every integer leaf equal."""
    tree = {"q": np.zeros(3, np.float32), "t": np.float32(0), "n": np.int32(0)}
    pk = staged.Packer(tree)
    one = pk.pack({"q": np.array([100.0, 1.0, -2.0], np.float32), "t": np.float32(np.inf), "n": np.int32(4)}, np)
    rows = lambda: {k: np.repeat(v[None], 3, axis=0) for k, v in one.items()}
    assert pk.rows_agree(rows(), 1e-3)
    r = rows()
    r["float32"][2, 1] += 0.05  # 5e-4 of the leaf's scale (100): agrees
    assert pk.rows_agree(r, 1e-3)
    r["float32"][2, 1] += 0.1  # 1.5e-3 of it: not
    assert not pk.rows_agree(r, 1e-3)
    r = rows()
    r["float32"][1, 3] = 5.0  # one row's inf (a fall time) finite
    assert not pk.rows_agree(r, 1e-3)
    r = rows()
    r["int32"][1, 0] = 5
    assert not pk.rows_agree(r, 1e-3)


def test_plan_option_is_checked_by_name():
    assert staged.check_plan(None) == ("staged" if jax.default_backend() == "gpu" else "scan")
    with pytest.raises(ValueError, match="rollout_plan"):
        staged.check_plan("unrolled")


@pytest.fixture(scope="module")
def staged_walker():
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend

    return MjxWalkSweepBackend(settle=0.5, chunk=4, rollout_plan="staged")


def test_staged_walk_reads_as_the_scan(walker, staged_walker):
    """The same cells through both plans: the same outcomes, the DCM errors, slips and
    footsteps equal to float32 rounding (the programs fuse differently); a batch of 3 is
    padded and cut back."""
    cols = (np.array([1.0, 0.0, 1.0]), np.deg2rad([0.0, 90.0, 200.0]), np.array([5.0, 30.0, 300.0]))
    assert not staged_walker.traced.is_set()
    scan, staged_ = walker.evaluate(*cols), staged_walker.evaluate(*cols)
    assert staged_walker.traced.is_set()  # the CLI's bounds thread waits for it
    # a parameter set of another layout (the stepping law's own velocity mix set) gets its own programs
    base = staged_walker.params
    staged_walker.params = walker.params = base._replace(step_vel_mix=0.0)
    try:
        mixed_scan, mixed_staged = walker.evaluate(*cols), staged_walker.evaluate(*cols)
    finally:
        staged_walker.params = walker.params = base
    assert len(staged_walker._run._compiled) >= 2
    np.testing.assert_array_equal(mixed_staged["recovered"], mixed_scan["recovered"])
    np.testing.assert_allclose(mixed_staged["max_xi_error"][:2], mixed_scan["max_xi_error"][:2], rtol=1e-3, atol=1e-4)
    np.testing.assert_array_equal(staged_["recovered"], scan["recovered"])
    assert not scan["recovered"][2]  # 300 N s: a fall, frozen and reported, next to walking cells
    np.testing.assert_allclose(staged_["t_fall"], scan["t_fall"], atol=0.01)
    for key in ("max_xi_error", "max_footstep_change"):
        np.testing.assert_allclose(staged_[key][:2], scan[key][:2], rtol=1e-3, atol=1e-4, err_msg=key)


def test_later_calls_start_from_the_shared_push_free_prefix(staged_walker):
    """Cells of one strategy walk the same ticks until the push: the first call keeps that
    state, a later call (other directions and impulses, same parameters) starts from it and
    reads exactly as the same call run from tick 0 (CPU: deterministic); a push time earlier
    than the kept tick, or rows whose states differ at the claimed tick, get no snapshot."""
    run = staged_walker._run
    run._snapshots.clear()
    first = (np.ones(3), np.deg2rad([0.0, 90.0, 180.0]), np.array([5.0, 20.0, 40.0]))
    later = (np.ones(3), np.deg2rad([45.0, 270.0, 300.0]), np.array([10.0, 300.0, 25.0]))
    staged_walker.evaluate(*first)
    skipped = run.prefix_ticks_skipped
    from_prefix = staged_walker.evaluate(*later)
    k0 = int(np.floor(staged_walker.t_push / float(staged_walker.h.mj.opt.timestep))) - 1
    assert run.prefix_ticks_skipped - skipped == k0 > 0.4 * staged_walker.n_ticks
    run._snapshots.clear()
    from_zero = staged_walker.evaluate(*later)
    assert run.prefix_ticks_skipped - skipped == k0  # nothing kept: run from tick 0
    for key in from_zero:
        np.testing.assert_array_equal(from_prefix[key], from_zero[key], err_msg=key)
    assert not from_zero["recovered"][1]  # 300 N s falls either way
    # a push 0.2 s earlier than the kept tick: its own prefix, from tick 0
    staged_walker.evaluate(*later, push_times=np.full(3, 0.05 - 0.2))
    assert run.prefix_ticks_skipped - skipped == k0
    # the kept prefixes of the latest parameter sets only: another set's values push the first out
    base = staged_walker.params
    try:
        staged.PREFIX_PARAM_SETS, keep = 1, staged.PREFIX_PARAM_SETS
        staged_walker.params = base._replace(kz=base.kz * 1.01)
        staged_walker.evaluate(*first)
        staged_walker.params = base
        staged_walker.evaluate(*later)
        assert run.prefix_ticks_skipped - skipped == k0 and len(run._snapshots) == 1
    finally:
        staged.PREFIX_PARAM_SETS, staged_walker.params = keep, base
    # rows that differ at the claimed tick (after their pushes began) are refused, not kept
    prefix, run.prefix = run.prefix, lambda cols: (run.n_ticks - 5, [0.0] * len(cols))
    try:
        run._snapshots.clear()
        refused = run.prefix_disagreed
        staged_walker.evaluate(*later)
        assert run.prefix_disagreed == refused + 1 and not any(run._snapshots.values())
    finally:
        run.prefix = prefix


TWO_DEVICES = textwrap.dedent("""
    import json, jax, numpy as np
    from dcmjax.sim.mjx_walk_backend import MjxWalkSweepBackend
    assert len(jax.local_devices()) == 2
    b = MjxWalkSweepBackend(settle=0.5, chunk=4, rollout_plan="staged")
    cols = (np.array([1.0, 1.0, 0.0]), np.deg2rad([0.0, 90.0, 90.0]), np.array([5.0, 300.0, 5.0]))
    out = b.evaluate(*cols)
    again = b.evaluate(*cols)  # from the kept prefix, its rows put back over both devices
    assert b.prefix_summary()["prefix_ticks_skipped"] > 0, b.prefix_summary()
    assert again["recovered"].tolist() == out["recovered"].tolist()
    print(json.dumps({k: np.asarray(v, float).tolist() for k, v in out.items()}))
""")


def test_staged_walk_sharded_over_two_cpu_devices_finishes():
    """Sharded over two XLA:CPU devices, the staged programs meet in all-reduces (the solver's
    loop over the batch); with several programs in flight that deadlocked on 2 cores, so
    there each program is waited for. The batch of 3 is padded to 4, 2 a device; a second
    call starts from the kept push-free prefix."""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", JAX_ENABLE_X64="1",
               JAX_PLATFORMS="cpu", DCMJAX_EXPORT_CACHE="", PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    res = subprocess.run([sys.executable, "-c", TWO_DEVICES], env=env, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert out["recovered"] == [1.0, 0.0, 1.0]


def test_bench_staged_names_a_bad_plan_or_batch_before_tracing():
    from experiments.bench_staged import PLANS, main

    with pytest.raises(ValueError, match="^plans: each one of"):
        main(["--plans", "scan,unrolled"])
    with pytest.raises(ValueError, match="^batch: must be >= 1"):
        main(["--batch", "0", "--plans", "scan"])
    assert PLANS["staged4"][0] == (1, 1, 2, 3)  # the benchmark's default cut is the library's
