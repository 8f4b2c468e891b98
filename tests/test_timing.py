"""Step-timing adaptation (dcmjax.timing, issue 12): the re-timed plan against eq. (1), the
rule against its defining properties, the generator option, the LIP and the bound."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import dcmjax as d
from dcmjax import capture, polygon
from dcmjax import timing as tm
from dcmjax.dcm import DOUBLE, SINGLE, phase_at
from dcmjax.push import ankle_terms

from .conftest import random_walk

GAIT = d.Gait(t_ss=0.5, t_ds=0.1, com_height=0.9)
B = float(GAIT.b)
FOOT = d.FootShape.rectangle(0.10, 0.06)
LIM = d.StepLimits()
TL = d.TimingLimits()
N_ERR = 64


def _durations(n1, changes):
    t = np.full(n1, 0.5)
    for k, v in changes.items():
        t[k] = v
    return jnp.asarray(t)


def _boundaries(gait, t_ss_steps):
    """Start times of every phase of the re-timed walk."""
    T = np.asarray(t_ss_steps)
    n = len(T) - 1
    out, t = [float(gait.t_start)], float(gait.t_start)
    for k in range(1, n):
        out += [t + T[k], t + T[k] + float(gait.t_ds)]
        t += T[k] + float(gait.t_ds)
    return np.asarray(out)


@jax.jit
def _eval(plan, t_ss_steps, ts):
    return jax.vmap(lambda t: d.dcm_at_timed.raw(plan, GAIT, t_ss_steps, t))(ts)


def test_nominal_durations_give_the_paper_functions():
    feet = jnp.asarray(random_walk(np.random.default_rng(3), 5))
    n = feet.shape[0] - 1
    T = tm.nominal_durations(GAIT, n + 1)
    p0, p1 = d.plan_dcm(feet, GAIT), d.plan_dcm_timed(feet, GAIT, T)
    np.testing.assert_allclose(p1.xi_ds0, p0.xi_ds0, atol=1e-14)
    np.testing.assert_allclose(p1.xi_ss0, p0.xi_ss0, atol=1e-14)
    ts = jnp.linspace(-0.1, float(d.walk_duration(GAIT, n + 1)) + 0.3, 997)

    def both(t):
        ph0, ph1 = phase_at(GAIT, n, t), d.phase_at_timed(GAIT, T, t)
        return (ph0, ph1, d.dcm_at.raw(p0, GAIT, t), d.dcm_at_timed.raw(p1, GAIT, T, t),
                ankle_terms(feet, GAIT, ph0), tm.ankle_terms_timed(feet, GAIT, T, ph1))

    ph0, ph1, s0, s1, a0, a1 = jax.jit(jax.vmap(both))(ts)
    np.testing.assert_array_equal(ph0.step, ph1.step)
    np.testing.assert_array_equal(ph0.kind, ph1.kind)
    np.testing.assert_allclose(ph0.local_time, ph1.local_time, atol=1e-12)
    for x, y in zip(s0[:3], s1[:3]):
        np.testing.assert_allclose(y, x, atol=1e-12)
    for x, y in zip(a0, a1):
        np.testing.assert_allclose(y, x, atol=1e-12)


def test_retimed_plan_satisfies_eq1_and_is_continuous_across_the_moved_touchdown():
    """Step 3 shortened to 0.32 s and step 4 lengthened to 0.63 s on a yawed, turning walk:
    the DCM velocity equals (xi - vrp)/b and the time derivative of xi (eq. (1)), and the
    DCM is continuous at every phase boundary, the moved touchdowns included."""
    feet = jnp.asarray(random_walk(np.random.default_rng(7), 5))
    n1 = feet.shape[0]
    T = _durations(n1, {3: 0.32, 4: 0.63})
    plan = d.plan_dcm_timed(feet, GAIT, T)
    end = float(tm.walk_duration_timed(GAIT, T))
    h = 1e-6
    ts = jnp.linspace(0.0, end + 0.2, 3001)
    s, sp, sm = _eval(plan, T, ts), _eval(plan, T, ts + h), _eval(plan, T, ts - h)
    np.testing.assert_allclose(s.xi_dot, (s.xi - s.vrp) / B, atol=1e-12)
    bnd = _boundaries(GAIT, T)
    away = np.min(np.abs(np.asarray(ts)[:, None] - bnd[None, :]), axis=1) > 2 * h
    fd = (np.asarray(sp.xi) - np.asarray(sm.xi)) / (2 * h)
    np.testing.assert_allclose(fd[away], np.asarray(s.xi_dot)[away], atol=1e-6)
    # continuity at the boundaries (a jump would show as a difference >> 2e-9 |xi_dot|), the
    # walk's end at rest on w_n; one evaluation of the same shape (one compilation)
    e = 1e-9
    probe = np.full(len(ts), end + 1.0)
    probe[: 2 * len(bnd)] = np.concatenate([bnd - e, bnd + e])
    p = _eval(plan, T, jnp.asarray(probe))
    xi_p = np.asarray(p.xi)
    assert np.max(np.abs(xi_p[: len(bnd)] - xi_p[len(bnd): 2 * len(bnd)])) < 1e-7
    np.testing.assert_allclose(xi_p[-1], plan.vrp_waypoints[-1], atol=1e-12)
    # the shortened single support ends at its new time
    assert np.isclose(bnd[5] - bnd[4], 0.32)
    kind, step = np.asarray(p.kind), np.asarray(p.step)
    assert (kind[5], kind[len(bnd) + 5], step[5], step[len(bnd) + 5]) == (SINGLE, DOUBLE, 3, 3)


def test_timed_f_step_is_the_derivative_of_the_retimed_dcm():
    """f_step (and the adjustable index) of the re-timed walk against autodiff of the
    re-timed DCM with respect to that footstep, in SS and DS, up to the end of the walk."""
    feet = jnp.asarray(random_walk(np.random.default_rng(11), 3))
    n1 = feet.shape[0]
    T = _durations(n1, {1: 0.41, 2: 0.6, 3: 0.35})
    bnd = _boundaries(GAIT, T)
    ts = np.concatenate([bnd[:-1] + 0.3 * np.diff(bnd), bnd[:-1] + 0.9 * np.diff(bnd)])

    def check(t):
        ph = d.phase_at_timed(GAIT, T, t)
        terms = tm.ankle_terms_timed(feet, GAIT, T, ph)
        idx = jnp.clip(terms.index, 0, n1 - 1)
        xi = lambda dp: d.dcm_at_timed.raw(d.plan_dcm_timed.raw(feet.at[idx, :2].add(dp), GAIT, T), GAIT, T, t).xi[:2]
        return terms.index, terms.f_step, jax.jacfwd(xi)(jnp.zeros(2))

    index, f, jac = jax.jit(jax.vmap(check))(jnp.asarray(ts))
    active = np.asarray(index) >= 0
    assert active.sum() >= len(ts) - 2
    want = np.asarray(f)[:, None, None] * np.eye(2)[None]
    np.testing.assert_allclose(np.asarray(jac)[active], want[active], atol=1e-12)


# --- the rule ------------------------------------------------------------------------------------


def _setting():
    feet = jnp.asarray(d.straight_walk(10))
    n1 = feet.shape[0]
    T = tm.nominal_durations(GAIT, n1)
    t = GAIT.single_support_start(3) + 0.1  # right stance, 0.4 s to go
    return feet, T, d.plan_dcm_timed(feet, GAIT, T), t


@jax.jit
def _adjust_and_replan(feet, T, t, errs, replan=0.0):
    """For each DCM error: re-time and adjust, re-plan with both, and say where the
    remaining error lies (signed distance to the re-timed ankle set). With ``replan``
    the footsteps after the moved one move by replan x dp too."""
    plan = d.plan_dcm_timed.raw(feet, GAIT, T)
    ref = d.dcm_at_timed.raw(plan, GAIT, T, t)
    n = feet.shape[0] - 1

    def one(e):
        xi = ref.xi.at[:2].add(e)
        a = d.timed_step_adjustment.raw(plan, GAIT, FOOT, LIM, TL, T, t, xi, replan)
        k = jnp.clip(a.index, 0)
        later = (jnp.arange(n + 1) > k)[:, None] & (a.index >= 0)
        feet2 = feet.at[:, :2].add(jnp.where(later, replan * a.dp, 0.0)).at[k, :2].set(a.footstep)
        plan2 = d.plan_dcm_timed.raw(feet2, GAIT, a.t_ss_steps)
        rem = xi[:2] - d.dcm_at_timed.raw(plan2, GAIT, a.t_ss_steps, t).xi[:2]
        poly = d.ankle_set_timed.raw(plan2, GAIT, FOOT, a.t_ss_steps, t)
        rel = polygon.rotation(feet[3, 2]).T @ (a.footstep - feet[3, :2])
        return a, polygon.signed_distance(poly, rem), rel

    return jax.vmap(one)(errs)


def _in_limits(rel):
    return (np.abs(rel[:, 0]) <= LIM.max_dx + 1e-9) & (rel[:, 1] >= 0.18 - 1e-9) & (rel[:, 1] <= 0.35 + 1e-9)


def test_no_error_no_retiming_and_a_forward_error_shortens_the_step_minimally():
    feet, T, plan, t = _setting()
    errs = jnp.zeros((N_ERR, 2)).at[:4].set(jnp.asarray([[0.0, 0.0], [0.02, 0.0], [0.06, 0.0], [0.2, 0.03]]))
    a, sd, rel = _adjust_and_replan(feet, T, t, errs)
    a, sd, rel = jax.tree_util.tree_map(lambda x: x[:4], (a, sd, rel))
    # vmap equals a loop of the checked, jitted function
    xi0 = d.dcm_at_timed(plan, GAIT, T, t).xi
    looped = [float(d.timed_step_adjustment(plan, GAIT, FOOT, LIM, TL, T, t, xi0.at[:2].add(e)).t_ss) for e in errs[:4]]
    np.testing.assert_allclose(np.asarray(a.t_ss), looped, rtol=1e-14)
    ch = np.asarray(a.retiming.changed)
    assert list(ch) == [False, False, True, True]
    np.testing.assert_array_equal(np.asarray(a.t_ss)[:2], 0.5)  # untouched: bit for bit
    assert np.all(np.asarray(a.t_ss)[2:] < 0.5) and np.all(np.asarray(a.t_ss) >= TL.min_ss - 1e-12)
    assert _in_limits(np.asarray(rel)).all()
    # the 6 cm error: feasible by shortening (to about 0.42 s), the footstep on the 0.20 m
    # limit, the remaining error on the boundary of the re-timed ankle set
    assert bool(a.retiming.feasible[2]) and np.isclose(float(rel[2, 0]), LIM.max_dx, atol=1e-9)
    assert abs(float(sd[2])) < 1e-9
    # minimal: 1 ms less shortening is infeasible
    t_ss = float(a.t_ss[2])
    b, _, _ = _adjust_and_replan(feet, T.at[3].set(t_ss + 1e-3), t, errs)
    assert float(b.retiming.residual_current[2]) > 0
    # the 20 cm error is infeasible in the bounds: the shortest allowed step minimises the residual
    assert not bool(a.retiming.feasible[3]) and np.isclose(float(a.t_ss[3]), TL.min_ss, atol=1e-9)
    assert float(a.retiming.residual[3]) > 0


def test_feasible_location_and_timing_leave_the_error_on_the_ankle_set_boundary():
    """Random errors in all directions and sizes at three instants of the single support:
    the footstep is always within the limits; wherever the rule finds the pair feasible the
    remaining error lies in the re-timed ankle set, on its boundary wherever the footstep
    or the timing had to change; where infeasible, no duration in the bounds does better
    (brute force over 400 durations)."""
    feet, T, plan, t0 = _setting()
    rng = np.random.default_rng(0)
    errs = rng.normal(size=(N_ERR, 2)) * rng.uniform(0.005, 0.25, size=(N_ERR, 1))
    for t in (t0 - 0.08, t0, t0 + 0.25):
        a, sd, rel = _adjust_and_replan(feet, T, t, jnp.asarray(errs))
        sd, rel, feas = np.asarray(sd), np.asarray(rel), np.asarray(a.retiming.feasible)
        assert _in_limits(rel).all()
        assert feas.sum() > 8 and (~feas).sum() > 4
        assert np.all(sd[feas] < 1e-9)
        moved = feas & ((np.linalg.norm(np.asarray(a.dp), axis=1) > 1e-9) | np.asarray(a.retiming.changed))
        assert np.all(np.abs(sd[moved]) < 1e-9)
        # infeasible: brute-force residual over the allowed durations
        loc = t - GAIT.single_support_start(3)
        taus = np.linspace(max(TL.min_ss - loc, TL.min_remaining), TL.max_ss - loc, 400)
        bad = np.resize(np.nonzero(~feas)[0], 8)
        grid = np.asarray(_residuals(feet, t, loc, jnp.asarray(errs[bad]), jnp.asarray(taus)))
        assert np.all(np.asarray(a.retiming.residual)[bad] <= grid.min(axis=1) + 1e-9)


def test_min_gain_keeps_the_timing_unless_the_residual_falls_by_more_than_it():
    """The hysteresis of TimingLimits.min_gain: a re-timing happens only where it lowers the
    residual by more than the margin, and then it is the exact rule's; 0 is the exact rule."""
    feet, T, plan, t = _setting()
    rng = np.random.default_rng(1)
    errs = jnp.asarray(rng.normal(size=(N_ERR, 2)) * rng.uniform(0.005, 0.25, size=(N_ERR, 1)))
    ref = d.dcm_at_timed(plan, GAIT, T, t).xi

    @jax.jit
    def rule(tl):
        return jax.vmap(lambda e: d.timed_step_adjustment.raw(plan, GAIT, FOOT, LIM, tl, T, t, ref.at[:2].add(e)))(errs)

    exact, zero = rule(TL), rule(TL._replace(min_gain=0.0))
    np.testing.assert_array_equal(np.asarray(exact.t_ss), np.asarray(zero.t_ss))
    gain = np.asarray(exact.retiming.residual_current) - np.asarray(exact.retiming.residual)
    ch0 = np.asarray(exact.retiming.changed)
    margin = float(np.median(gain[ch0]))  # splits the exact rule's re-timings in two
    held = rule(TL._replace(min_gain=margin))
    ch = np.asarray(held.retiming.changed)
    assert ch.sum() >= 4 and (ch0 & ~ch).sum() >= 4
    np.testing.assert_array_equal(ch, ch0 & (gain > margin))
    np.testing.assert_allclose(np.asarray(held.t_ss)[ch], np.asarray(exact.t_ss)[ch], rtol=1e-14)
    np.testing.assert_array_equal(np.asarray(held.t_ss)[~ch], 0.5)
    assert np.all(np.asarray(held.retiming.residual)[~ch] == np.asarray(held.retiming.residual_current)[~ch])
    with pytest.raises(ValueError, match="timing_limits.min_gain"):
        d.TimingLimits(min_gain=-0.01).validate()
    assert tm.limits_from_option(["0.3", "0.7", "0.1"]).min_gain == 0.0
    assert tm.limits_from_option([0.3, 0.7, 0.1, 0.02]).min_gain == 0.02
    with pytest.raises(ValueError, match="--timing-limits"):
        tm.limits_from_option([0.3, 0.7])


@jax.jit
def _residuals(feet, t, loc, errs, taus):
    """r(u) at the current timing for every (error, remaining time): the residual_current of
    a plan re-timed to loc + tau."""

    def one(e, tau):
        T = tm.nominal_durations(GAIT, feet.shape[0]).at[3].set(loc + tau)
        plan = d.plan_dcm_timed.raw(feet, GAIT, tm.nominal_durations(GAIT, feet.shape[0]))
        xi = d.dcm_at_timed.raw(plan, GAIT, tm.nominal_durations(GAIT, feet.shape[0]), t).xi.at[:2].add(e)
        return d.timed_step_adjustment.raw(plan, GAIT, FOOT, LIM, TL, T, t, xi).retiming.residual_current

    return jax.vmap(lambda e: jax.vmap(lambda tau: one(e, tau))(taus))(errs)


def test_rule_is_differentiable_and_checks_its_inputs():
    feet, T, plan, t = _setting()
    xi0 = d.dcm_at_timed(plan, GAIT, T, t).xi

    def t_ss(ex, foot_len, com_height):
        g = GAIT._replace(com_height=com_height)
        p = d.plan_dcm_timed.raw(feet, g, T)
        xi = d.dcm_at_timed.raw(p, g, T, t).xi.at[0].add(ex)
        return d.timed_step_adjustment.raw(p, g, d.FootShape.rectangle(foot_len, 0.06), LIM, TL, T, t, xi).t_ss

    x = jnp.asarray([0.06, 0.10, 0.9])  # feasible by shortening: t_ss about 0.42 s
    f = lambda v: t_ss(*v)
    hk = 1e-6
    grads, fd = jax.jit(lambda x: (jax.grad(f)(x), jax.vmap(lambda e: (f(x + hk * e) - f(x - hk * e)) / (2 * hk))(
        jnp.eye(3))))(x)
    assert np.all(np.isfinite(np.asarray(grads)))
    np.testing.assert_allclose(np.asarray(grads), np.asarray(fd), rtol=1e-5, atol=1e-8)
    assert float(grads[0]) < 0 and float(grads[1]) > 0  # a larger error: shorter; a larger foot: less
    with pytest.raises(ValueError, match="timing_limits.max_ss"):
        d.timed_step_adjustment(plan, GAIT, FOOT, LIM, d.TimingLimits(0.5, 0.4, 0.1), T, t, xi0)
    with pytest.raises(ValueError, match="t_ss_steps"):
        d.dcm_at_timed(plan, GAIT, T[:-1], t)


# --- generator and LIP -------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def forward_push():
    """A 40 N s forward push 0.05 s into the right-stance single support of step 3 (the
    sweep's setting), strategies ankle+step (v = 1) and ankle+step+timing (v = 2) decoded as
    the sweep backend does, recorded; one jit."""
    from dcmjax.sim import Push, lip_default_params, lip_rollout
    from dcmjax.sim.lip import strategy_params

    feet = jnp.asarray(d.straight_walk(6))
    t_push = GAIT.single_support_start(3) + 0.05

    def one(v):
        push = Push(jnp.asarray(0.0), jnp.asarray(40.0), jnp.asarray(t_push), jnp.asarray(0.1))
        return lip_rollout(strategy_params(lip_default_params(), v), feet, push, int(round((t_push + 2.0) / 1e-3)),
                           record=True, timed=True)[0]

    return jax.jit(jax.vmap(one))(jnp.asarray([1.0, 2.0]))


class _Run:
    """Stands in for a compiled batch rollout: records the strategy columns it gets."""

    n_devices = 1

    def __init__(self, tag):
        self.tag, self.seen = tag, []

    def __call__(self, params, st, di, im, tp):
        from dcmjax.sim import RolloutResult

        st = np.asarray(st)
        self.seen.append(st)
        k = len(st)
        z = np.zeros(k)
        return RolloutResult(st > 0.5, np.full(k, np.inf), self.tag + st, np.zeros((k, 3)) + np.asarray(di)[:, None],
                             z, None, np.zeros((k, 3)) - 0.1 * self.tag)


def test_sweep_backend_routes_the_timing_strategy_to_its_own_rollout():
    """v <= 1.5 cells go to the paper's rollout only (so their results cannot change when
    the timing strategy joins a sweep); v > 1.5 to the timed one; results come back in order."""
    from types import SimpleNamespace

    from dcmjax.sim import LipSweepBackend
    from dcmjax.sim.lip import LipParams, strategy_params

    fake = SimpleNamespace(t_push=1.0, t_ss0=0.95, dtype=jnp.float64, params=None, settle=2.0, chunk=8,
                           one_shape=False, split_batches=False, _run=_Run(0.0), _run_timed=_Run(1.0))
    strat = np.array([2.0, 0.0, 1.0, 2.0, 1.0])
    out = LipSweepBackend.evaluate(fake, strat, np.arange(5.0), np.ones(5))
    plain_seen, timed_seen = np.concatenate(fake._run.seen), np.concatenate(fake._run_timed.seen)  # (zero-padded)
    assert np.sum(plain_seen == 1.0) == 2 and not np.any(plain_seen > 1.5)
    assert np.sum(timed_seen == 2.0) == 2 and not np.any((timed_seen > 0) & (timed_seen <= 1.5))
    np.testing.assert_array_equal(out["max_xi_error"], [3.0, 0.0, 1.0, 3.0, 1.0])
    np.testing.assert_array_equal(out["max_footstep_change"], np.arange(5.0))
    np.testing.assert_array_equal(out["ss_change"], [-0.1, 0, 0, -0.1, 0])
    plain = LipSweepBackend.evaluate(fake, strat[1:3], np.arange(2.0), np.ones(2))
    assert "ss_change" not in plain  # the paper's strategies alone: the outputs they always had
    gen = jax.vmap(lambda v: strategy_params(LipParams(gen=d.GeneratorParams()), v).gen)(jnp.asarray([0.0, 1.0, 2.0]))
    np.testing.assert_array_equal(gen.stepping, [0.0, 1.0, 1.0])
    np.testing.assert_array_equal(gen.timing, [0.0, 0.0, 1.0])
    assert d.GeneratorParams().timing == 0.0 and d.init_state(np.zeros((4, 3))).ss_change is None


def test_lip_forward_push_recovers_only_with_timing_and_the_swing_follows_it(forward_push):
    r = forward_push
    assert list(np.asarray(r.recovered)) == [False, True]
    np.testing.assert_array_equal(np.asarray(r.ss_change)[0], 0.0)  # v = 1: the planned timing
    tr = jax.tree_util.tree_map(lambda a: np.asarray(a)[1], r.trajectory)
    t = tr.t
    ss3 = (tr.step == 3) & (tr.kind == SINGLE)
    t_ss3 = float(tr.ss_duration[ss3][-1])
    assert TL.min_ss - 1e-9 <= t_ss3 < 0.5 - 0.05  # the pushed step was shortened
    t0 = GAIT.single_support_start(3)
    # the single support ends (the foot lands) at the re-timed touchdown, within a tick
    assert abs(float(t[ss3][-1]) + 1e-3 - (t0 + t_ss3)) < 1.5e-3
    # the swing reference reached its target by then: min-jerk over the re-timed duration
    k = np.nonzero(ss3)[0][-1]
    target = tr.footsteps[k, 4, :2]
    assert np.linalg.norm(tr.swing_ref[k] - target) < 2e-3
    assert float(np.asarray(r.footstep_change)[1, 4]) > 0.04  # and the footstep moved too
    # after the last adjustment of step 3 the reference DCM is continuous through the moved
    # touchdown and satisfies eq. (1): its difference quotient is (xi_ref - vrp_ref)/b
    last = np.nonzero(ss3 & (np.linalg.norm(tr.xi_error_step, axis=1) > 1e-9))[0]
    k0 = (last[-1] if len(last) else np.nonzero(ss3)[0][0]) + 2
    k1 = np.nonzero(tr.step == 4)[0][0] - 1  # through the double support of step 3
    dq = np.diff(tr.xi_ref[k0:k1, :2], axis=0) / 1e-3
    mid = 0.5 * (tr.xi_ref[k0:k1 - 1] + tr.xi_ref[k0 + 1:k1])[:, :2]
    vrp = 0.5 * (tr.vrp_ref[k0:k1 - 1] + tr.vrp_ref[k0 + 1:k1])[:, :2]
    jump = np.linalg.norm(dq - (mid - vrp) / B, axis=1)
    assert k1 - k0 > 50 and np.max(jump) < 0.02, np.max(jump)


# --- the bound -------------------------------------------------------------------------------------------


def test_bound_with_timing_freedom():
    deg = np.arange(0.0, 360.0, 45.0)
    st = capture.paper_setting(n_steps=4)
    # a fixed schedule (lo = hi): the supports of the closed form (C4)
    h, dirs = capture.capture_supports_timing(st["foot"], LIM, -1.0, jnp.asarray([0.45, 0.45]),
                                              jnp.asarray([0.5, 0.5]), st["b"], 4, 0.0, 720)
    regions = capture.capture_regions(st["foot"], LIM, -1.0, 0.45, 0.5, st["b"], 4)
    want = jnp.max(jnp.einsum("kvd,md->kmv", regions, dirs), axis=2)
    np.testing.assert_allclose(np.asarray(h), np.asarray(want), atol=1e-12)
    # no timing freedom beyond the schedule's: the existing bound (to the direction sampling)
    base = np.asarray(capture.sweep_bound(deg, n_steps=4))
    same = np.asarray(capture.sweep_bound_timing(deg, d.TimingLimits(0.5, 0.5, 0.05), n_steps=4))
    np.testing.assert_allclose(same, base, rtol=2e-4)
    free = np.asarray(capture.sweep_bound_timing(deg, n_steps=4))
    assert np.all(free >= base - 1e-9) and free[0] > 1.5 * base[0]  # forward: the step limit no longer caps it
    # monotone in the freedom
    tighter = np.asarray(capture.sweep_bound_timing(deg, d.TimingLimits(0.4, 0.6, 0.1), n_steps=4))
    assert np.all(tighter <= free + 1e-9) and np.all(tighter >= base - 1e-9)


def test_results_carry_the_timing_bound_and_a_backend_without_timing_refuses_the_strategy(tmp_path):
    import json

    from dcmjax.sweep import STRATEGIES, SweepConfig, run_sweep, write_results
    from experiments import fig5_polar_sweep

    class Threshold:  # recovers below 10 (1 + v) N s
        def evaluate(self, v, directions, impulses):
            ok = impulses < 10.0 * (1.0 + v)
            z = np.zeros(len(v))
            return {"recovered": ok, "t_fall": np.where(ok, np.inf, 1.0), "max_xi_error": z, "max_footstep_change": z}

    assert STRATEGIES["ankle+step+timing"] == 2.0
    cfg = SweepConfig(directions=4, max_impulse=40.0, coarse_step=8.0, resolution=2.0,
                      strategies=("ankle", "ankle+step", "ankle+step+timing"))
    res = run_sweep(cfg, Threshold())
    assert list(res["ankle+step+timing"]) == [28.0] * 4 and list(res["ankle+step"]) == [18.0] * 4
    doc = write_results(str(tmp_path), cfg, res, np.full(4, 20.0), {}, extra_bounds={"bound_timing_ns": np.full(4, 30.0)})
    saved = json.load(open(tmp_path / "results.json"))
    assert saved["bound_timing_ns"] == [30.0] * 4 == doc["bound_timing_ns"] and saved["bound_ns"] == [20.0] * 4
    head, row = open(tmp_path / "results.csv").read().splitlines()[:2]
    assert head == "direction_deg,ankle,ankle+step,ankle+step+timing,bound,bound_timing" and row == "0,8,18,28,20,30"
    with pytest.raises(SystemExit, match="ankle\\+step\\+timing needs a backend"):
        fig5_polar_sweep.main(["--backend", "mjx", "--mjx-standing", "--strategies", "ankle,ankle+step+timing",
                               "--directions", "4", "--out", str(tmp_path / "mjx"), "--no-progress"])
