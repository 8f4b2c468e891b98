"""Re-planning together with step-timing adaptation (GeneratorParams.replan with a timed state):
the shift gain of a re-timed walk, the rule's defining property with the later footsteps
moving along, and the tick against re-planning the moved, re-timed walk."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import dcmjax as d
from dcmjax import timing as tm
from dcmjax.push import plan_shift_gain

from .conftest import random_walk
from .test_replan import assert_moved_by_replan
from .test_timing import _adjust_and_replan

GAIT = d.Gait(t_ss=0.5, t_ds=0.1, com_height=0.9)
FOOT = d.FootShape.rectangle(0.10, 0.06)
LIM = d.StepLimits()
TL = d.TimingLimits()


@jax.jit
def _timed_shift_response(feet, T, t):
    """(index, f_plan of the re-timed terms, xi(p_index .. p_n moved +1 m in x) - xi) at t."""
    n = feet.shape[0] - 1
    ph = d.phase_at_timed(GAIT, T, t)
    terms = tm.ankle_terms_timed(feet, GAIT, T, ph)
    moved = feet.at[:, 0].add(jnp.where(jnp.arange(n + 1) >= terms.index, 1.0, 0.0))
    xi = lambda f: d.dcm_at_timed.raw(d.plan_dcm_timed.raw(f, GAIT, T), GAIT, T, t).xi
    return terms.index, plan_shift_gain(terms, n), xi(moved) - xi(feet)


@given(st.integers(2, 5), st.integers(0, 2**31 - 1), st.lists(st.floats(0.3, 0.7), min_size=8, max_size=8),
       st.floats(0, 1))
def test_shift_gain_holds_for_a_retimed_walk(n_steps, seed, durations, frac):
    feet = jnp.asarray(random_walk(np.random.default_rng(seed), n_steps))
    n1 = feet.shape[0]
    T = jnp.asarray(durations[:n1])
    t = float(GAIT.t_start) + frac * float(tm.walk_duration_timed(GAIT, T) - GAIT.t_start) * (1 - 1e-9)
    index, f, dxi = _timed_shift_response(feet, T, jnp.asarray(t))
    if int(index) < 0:
        return
    np.testing.assert_allclose(dxi[:2], [float(f), 0.0], atol=1e-9)


def _setting():
    feet = jnp.asarray(d.straight_walk(10))
    T = tm.nominal_durations(GAIT, feet.shape[0])
    return feet, T, d.plan_dcm_timed(feet, GAIT, T)


def _adjust_replan_and_check(errs, loc, replan):
    """:func:`tests.test_timing._adjust_and_replan` at local time ``loc`` of the right-stance
    single support of step 3, the later footsteps moving by replan x dp."""
    feet, T, _ = _setting()
    return _adjust_and_replan(feet, T, float(GAIT.single_support_start(3)) + loc, errs, replan)


@given(st.floats(0, 1), st.sampled_from([0.02, 0.1, 0.3]), st.integers(0, 2**31 - 1))
def test_feasible_timing_with_replan_leaves_the_error_on_the_ankle_set_boundary(replan, loc, seed):
    """The rule's defining property with the later footsteps moving along: wherever the
    rule finds the location + timing pair feasible, the remaining error of the moved and
    re-timed walk lies in its ankle set, on the boundary wherever the footstep or the
    timing changed; the footstep always within the limits."""
    rng = np.random.default_rng(seed)
    errs = rng.normal(size=(48, 2)) * rng.uniform(0.005, 0.25, size=(48, 1))
    a, sd, rel = _adjust_replan_and_check(jnp.asarray(errs), loc, replan)
    sd, rel, feas = np.asarray(sd), np.asarray(rel), np.asarray(a.retiming.feasible)
    assert (np.abs(rel[:, 0]) <= LIM.max_dx + 1e-9).all() and (rel[:, 1] >= 0.18 - 1e-9).all()
    assert feas.sum() > 4
    assert np.all(sd[feas] < 1e-9)
    moved = feas & ((np.linalg.norm(np.asarray(a.dp), axis=1) > 1e-9) | np.asarray(a.retiming.changed))
    assert np.all(np.abs(sd[moved]) < 1e-9)


def test_replan_lowers_the_retiming_needed_for_a_forward_error():
    """Moving the rest of the plan along makes each metre of the step count for more (its
    gain rises from K to 1 - alpha_DS,0 > K), so a forward error the 0.20 m limit caps
    needs less shortening of the step with replan = 1 than without."""
    errs = jnp.asarray([[0.06, 0.0], [0.09, 0.0]])
    a0, sd0, _ = _adjust_replan_and_check(errs, 0.1, 0.0)
    a1, sd1, _ = _adjust_replan_and_check(errs, 0.1, 1.0)
    t0, t1 = np.asarray(a0.t_ss), np.asarray(a1.t_ss)
    assert bool(a0.retiming.changed[0]) and np.all(t1 > t0 + 1e-3) and np.all(t1 <= 0.5)
    assert np.all(np.abs(np.asarray(sd1)[np.asarray(a1.retiming.feasible)]) < 1e-9)


@given(st.floats(0, 1), st.tuples(st.floats(-0.15, 0.15), st.floats(-0.1, 0.1)), st.floats(0.01, 0.45))
def test_timed_tick_with_replan_equals_replanning_the_moved_retimed_walk(replan, err, loc):
    feet, T, plan = _setting()
    params = d.GeneratorParams(gait=GAIT, foot=FOOT, timing=1.0, replan=replan)
    t = float(GAIT.single_support_start(3)) + loc
    xi = d.dcm_at_timed(plan, GAIT, T, t).xi.at[:2].add(jnp.asarray(err))
    s, out = d.generator_tick(params, d.init_state(feet, timing=True), d.GeneratorInputs(jnp.asarray(t), xi, jnp.zeros(2)))
    T2 = GAIT.t_ss + s.ss_change
    if not assert_moved_by_replan(s.footsteps, feet, out, replan):
        return
    np.testing.assert_allclose(float(out.ss_duration), float(T2[3]), atol=1e-14)
    ref2 = d.dcm_at_timed(d.plan_dcm_timed(s.footsteps, GAIT, T2), GAIT, T2, t)
    np.testing.assert_allclose(out.xi_ref, ref2.xi, atol=1e-12)  # the moved, re-timed walk's reference


def test_sweep_runs_timing_with_replan_and_refuses_it_standing(tmp_path):
    from experiments import fig5_polar_sweep as F

    common = ["--directions", "4", "--no-progress"]
    with pytest.raises(SystemExit, match="replan: only on a walking robot"):
        F.main(["--backend", "mjx", "--mjx-standing", "--replan", "1", "--out", str(tmp_path / "s")] + common)
    out = tmp_path / "lip"
    F.main(["--backend", "lip", "--replan", "1", "--strategies", "ankle+step,ankle+step+timing",
            "--out", str(out)] + common)
    import json

    doc = json.load(open(out / "results.json"))
    step, timed = np.asarray(doc["max_push_ns"]["ankle+step"]), np.asarray(doc["max_push_ns"]["ankle+step+timing"])
    assert doc["config"]["replan"] == 1.0
    assert timed[0] > step[0]  # forward: the timing still adds to the re-planning walk
    assert np.all(timed >= step - 1)
