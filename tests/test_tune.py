"""dcmjax.tune: gradients through the LIP rollout, one optax step, parameter constraints.

A small batch (3 directions, one boundary push and one 10 N s push each) and a short
horizon (0.6 s after the push start, 600 ticks) keep this fast; float64 (conftest).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from dcmjax import tune as T
from dcmjax.sim.lip import lip_default_params

CFG = T.TuneConfig(directions=3, large_factors=(1.0,), small_impulses=(10.0,), horizon=0.6)


@pytest.fixture(scope="module")
def objective():
    return T.make_objective(CFG, dtype=jnp.float64)


def test_gradient_matches_central_differences(objective):
    # At the paper's parameters the objective is smooth: no push sits on a switch of
    # the ankle-set projection, the step limits or the CoP cap (checked: the central
    # difference is the same for h = 1e-4 and 1e-5 to ~1e-9). Truncation error of the
    # central difference is O(h^2 f''') ~ 1e-10 and round-off ~eps |f| / h ~ 1e-11, so a
    # relative tolerance of 1e-5 leaves wide room yet catches any wrong derivative
    # (observed: ~1e-9).
    theta = T.from_params(0.10, 0.06, 3.0, swing_speed=3.0)
    res = T.check_gradients(objective, theta, h=1e-5)
    assert set(res) == {"foot_l", "foot_w", "k_xi", "swing_speed"}
    for name, r in res.items():
        assert np.isfinite(r["autodiff"]), name
        assert r["rel_err"] < 1e-5 or r["abs_err"] < 1e-8, (name, r)
    # the gradient is informative: the foot and the gain both matter
    assert abs(res["foot_w"]["autodiff"]) > 1e-3 and abs(res["k_xi"]["autodiff"]) > 1e-3


def test_one_optax_step_decreases_loss(objective):
    theta = T.from_params()
    opt = T.make_optimizer(0.05)
    update = T.make_update(objective, opt)
    new_theta, _, loss0, gnorm, _ = update(theta, opt.init(theta))
    loss1, _ = jax.jit(objective.value)(new_theta)
    assert np.isfinite(float(gnorm)) and float(gnorm) > 0
    assert float(loss1) < float(loss0)


@pytest.mark.parametrize("x", [-1e6, -800.0, -40.0, 0.0, 40.0, 800.0, 1e6, np.inf, -np.inf])
def test_constraints_hold_for_extreme_theta(x):
    base = lip_default_params()
    theta = {k: jnp.asarray(x, jnp.float64) for k in ("foot_l", "foot_w", "k_xi", "swing_speed")}
    p = T.to_params(theta, base)
    v = np.asarray(p.gen.foot.vertices)
    real = np.asarray(base.real_foot.vertices)
    hl, hw = np.abs(v[:, 0]).max(), np.abs(v[:, 1]).max()
    assert 0 < hl < np.abs(real[:, 0]).max() and 0 < hw < np.abs(real[:, 1]).max()
    assert 0 < hl < T.L_MAX and 0 < hw < T.W_MAX
    k = np.asarray(p.gen.k_xi)
    assert k.shape == (3,) and np.all((k >= T.K_MIN) & (k <= T.K_MAX))
    assert T.S_MIN <= float(p.swing_speed) <= T.S_MAX
    e = T.export_params(theta)
    assert 0 < e["foot_length"] < 0.19 and 0 < e["foot_width"] < 0.095


def test_from_params_roundtrip():
    e = T.export_params(T.from_params(0.12, 0.07, 5.0, swing_speed=2.0))
    assert e == pytest.approx({"foot_length": 0.12, "foot_width": 0.07, "k_xi": 5.0, "swing_speed": 2.0}, rel=1e-9)
    with pytest.raises(ValueError, match="foot"):
        T.from_params(0.20, 0.06)
    with pytest.raises(ValueError, match="k_xi"):
        T.from_params(k_xi=25.0)


def test_optax_loop_resumes_from_a_checkpoint_exactly():
    """A run killed after 2 of 5 steps and resumed from its JSON checkpoint gives the
    uninterrupted run's log and theta (the optimizer state travels through JSON)."""
    import json

    import jax
    import jax.numpy as jnp
    import optax

    from dcmjax.tune import checkpoint_leaves, make_optimizer, optax_loop, restore_leaves

    opt = make_optimizer(0.1)
    f = lambda th: jnp.sum((th["a"] - 1.5) ** 2) + jnp.sum(jnp.cos(3.0 * th["b"]))

    def update(th, st):
        loss, g = jax.value_and_grad(f)(th)
        upd, st = opt.update(g, st, th)
        return optax.apply_updates(th, upd), st, loss, optax.tree.norm(g), {}

    entry = lambda k, loss, gn, aux, th, wall: {"step": k, "loss": float(loss), "theta": {n: float(v) for n, v in th.items()}}
    final = lambda th: entry(5, f(th), None, {}, th, 0.0)
    theta0 = {"a": jnp.asarray(0.0), "b": jnp.asarray(0.3)}
    _, full = optax_loop(update, theta0, opt.init(theta0), 5, entry, final, "t", progress=False)

    saved = {}

    def on_step(log, th, st):
        if len(log) == 2:
            saved["doc"] = json.loads(json.dumps({"log": log, "theta": {n: float(v) for n, v in th.items()},
                                                  "opt_state": checkpoint_leaves(st)}))
            raise KeyboardInterrupt  # killed here

    try:
        optax_loop(update, theta0, opt.init(theta0), 5, entry, final, "t", progress=False, on_step=on_step)
    except KeyboardInterrupt:
        pass
    doc = saved["doc"]
    th = {n: jnp.asarray(v) for n, v in doc["theta"].items()}
    resume = (doc["log"], th, restore_leaves(opt.init(th), doc["opt_state"]))
    _, resumed = optax_loop(update, theta0, opt.init(theta0), 5, entry, final, "t", progress=False, resume=resume)
    assert [e["step"] for e in resumed] == [e["step"] for e in full]
    np.testing.assert_allclose([e["loss"] for e in resumed], [e["loss"] for e in full], rtol=1e-12)
    with pytest.raises(ValueError, match="checkpoint"):
        restore_leaves(opt.init(th), doc["opt_state"][:-1])
    # rank: the lowest (violation, loss) wins over the lowest loss
    viol = lambda e: max(0.0, e["theta"]["a"] - 0.25)  # a constraint a <= 0.25 the descent leaves
    best, log = optax_loop(update, theta0, opt.init(theta0), 5, entry, final, "t", progress=False,
                           rank=lambda e: (viol(e), e["loss"]))
    ok = [e for e in log if viol(e) == 0.0]
    assert ok and len(ok) < len(log) and min(e["loss"] for e in log) < min(e["loss"] for e in ok)
    want = min(ok, key=lambda e: e["loss"])["theta"]
    assert {n: float(v) for n, v in best.items()} == pytest.approx(want, rel=1e-6)
