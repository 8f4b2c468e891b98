"""Step-timing adaptation on the walking MJX humanoid (issue 12): the generator's re-timed
single support drives the phase, the load split and the swing path of the whole-body
controller (CPU, CI-affordable: batch 2, one compilation)."""

import numpy as np
import pytest

from dcmjax.dcm import DOUBLE, SINGLE


@pytest.fixture(scope="module")
def timed_runs():
    """Two walks on the timed generator state, a 30 N s forward push 0.05 s into the right
    stance of step 3 (the adjusted footstep hits the 0.20 m limit): ankle + stepping
    (timing off) and ankle + stepping + timing."""
    import jax
    import jax.numpy as jnp

    from dcmjax.robots import load_robot
    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.sim.common import Push

    h = load_robot("toro")
    d0, feet, p0 = W.walk_setup(h, 6)
    gait = p0.gen.gait
    t_ss0 = gait.single_support_start(3)
    dtype = d0.qpos.dtype
    n_ticks = int(round((t_ss0 + 0.65) / float(h.mj.opt.timestep)))

    def one(timing):
        push = Push(jnp.asarray(0.0, dtype), jnp.asarray(30.0, dtype), jnp.asarray(t_ss0 + 0.05, dtype),
                    jnp.asarray(0.1, dtype))
        p = p0._replace(gen=p0.gen._replace(timing=timing), push=push)
        res, tr = W.rollout(h, p, jnp.asarray(feet, dtype), n_ticks, d0, record=True, timed=True)
        return res, (tr.t, tr.step, tr.kind, tr.ss_duration, tr.swing_ref, tr.footsteps, tr.fallen)

    res, tr = jax.jit(jax.vmap(one))(jnp.asarray([0.0, 1.0], dtype))
    return jax.tree_util.tree_map(np.asarray, (res, tr)) + (gait, t_ss0, p0)


def test_timing_off_keeps_the_planned_durations(timed_runs):
    res, (t, step, kind, ss_dur, *_), gait, t_ss0, _ = timed_runs
    assert np.all(res.ss_change[0] == 0.0)
    assert np.allclose(ss_dur[0], float(gait.t_ss))
    # the pushed single support ends on the plan
    ds = np.nonzero((step[0] == 3) & (kind[0] == DOUBLE))[0][0]
    assert abs(t[0, ds] - (t_ss0 + float(gait.t_ss))) < 0.0021


def test_timing_shortens_the_capped_step_and_the_walk_follows(timed_runs):
    res, (t, step, kind, ss_dur, swing_ref, footsteps, fallen), gait, t_ss0, p0 = timed_runs
    change = float(res.ss_change[1, 3])
    assert change < -0.05, res.ss_change[1]  # the step limit bites: the single support of step 3 is shortened
    t_new = float(gait.t_ss) + change
    lim = p0.gen.timing_limits
    assert float(lim.min_ss) - 1e-9 <= t_new <= float(lim.max_ss) + 1e-9
    # the phase follows: the double support after step 3 starts at the re-timed touchdown
    ds = np.nonzero((step[1] == 3) & (kind[1] == DOUBLE))[0][0]
    assert abs(t[1, ds] - (t_ss0 + t_new)) < 0.0021
    # the swing path's progress (the share of the way from lift-off to the footstep it is
    # swinging to, which the stepping strategy may move) stays continuous through the
    # re-timing: it never jumps along the path, only runs faster (min-jerk peak rate
    # 1.875 / t_sw: about 0.015 per 2 ms tick at t_sw = 0.25 s) ...
    ss = np.nonzero((step[1] == 3) & (kind[1] == SINGLE))[0]
    start, target = swing_ref[1, ss[0], 0], footsteps[1, ss, 4, 0]
    share = (swing_ref[1, ss, 0] - start) / (target - start)
    assert np.all(np.diff(share) > -1e-9) and np.diff(share).max() < 0.02, np.diff(share).max()
    # ... and reaches the adjusted footstep by sw_frac of the new single support
    k_reach = ss[0] + int(np.ceil(float(p0.sw_frac) * t_new / 0.002)) + 1
    target = footsteps[1, min(k_reach, ss[-1]), 4, :2]
    assert np.linalg.norm(swing_ref[1, min(k_reach, ss[-1]), :2] - target) < 1e-3
    assert np.all(np.isfinite(ss_dur[1])) and not fallen[1, ss].any()
