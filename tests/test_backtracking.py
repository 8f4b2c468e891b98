"""The backtracking optimizer loop (dcmjax.optim.optax_loop with ``accept``) and the walking
tuner's use of it: every iterate it keeps satisfies the acceptance, a rejected step is
retried halfway back, the loop stops after ``backtracks`` halvings in a row, a run killed
anywhere resumes to the same log, and bad options are named before anything runs."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dcmjax import tune_walk as TW
from dcmjax.optim import best_index, checkpoint_leaves, make_optimizer, optax_loop, restore_leaves


def _problem(lr, cap):
    """loss -a - 0.1 b (descends toward a -> inf), and an acceptance a <= cap."""
    opt = make_optimizer(lr)
    f = lambda th: -th["a"] - 0.1 * th["b"] + 0.01 * th["b"] ** 2

    def update(th, s):
        loss, g = jax.value_and_grad(f)(th)
        upd, s = opt.update(g, s, th)
        return optax.apply_updates(th, upd), s, loss, optax.tree.norm(g), {}

    entry = lambda k, loss, gn, aux, th, wall: {"step": k, "loss": float(loss),
                                                "theta": {n: float(v) for n, v in th.items()}}
    final = lambda th: entry(-1, f(th), None, {}, th, 0.0)
    accept = lambda e, earlier: e["theta"]["a"] <= cap
    theta0 = {"a": jnp.asarray(0.0), "b": jnp.asarray(0.0)}
    return opt, update, entry, final, accept, theta0


@settings(max_examples=25, deadline=None)
@given(lr=st.floats(0.02, 0.5), cap=st.floats(0.05, 2.0), backtracks=st.integers(0, 4), steps=st.integers(1, 12))
def test_backtracking_keeps_the_acceptance_and_retries_halfway(lr, cap, backtracks, steps):
    opt, update, entry, final, accept, theta0 = _problem(lr, cap)
    best, log = optax_loop(update, theta0, opt.init(theta0), steps, entry, final, "t", progress=False,
                           accept=accept, backtracks=backtracks)
    assert log[0]["accepted"]
    for e in log:
        assert e["accepted"] == (e["theta"]["a"] <= cap) or e is log[0]
    run = 0
    for i, e in enumerate(log):
        run = 0 if e["accepted"] else run + 1
        assert run <= backtracks + 1
        if not e["accepted"] and i + 1 < len(log):  # the retry: halfway from the last accepted theta
            base = next(x for x in reversed(log[:i]) if x["accepted"])["theta"]
            for n in ("a", "b"):
                assert log[i + 1]["theta"][n] == pytest.approx((base[n] + e["theta"][n]) / 2, rel=1e-12, abs=1e-12)
    if len(log) <= steps:  # stopped early: only by backtracks + 1 rejections in a row
        assert all(not e["accepted"] for e in log[-(backtracks + 1):])
    else:
        assert len(log) == steps + 1
    ok = [e for e in log if e["accepted"]]
    assert float(best["a"]) == pytest.approx(min(ok, key=lambda e: e["loss"])["theta"]["a"], rel=1e-12)
    assert float(best["a"]) <= cap
    assert log[best_index(log)]["accepted"]


def test_backtracking_rejects_and_stops_on_a_tight_acceptance():
    """A cap the first full step overshoots: at least one rejection, and with 0 halvings
    allowed the loop stops right after it, returning the start."""
    opt, update, entry, final, accept, theta0 = _problem(0.3, 0.1)
    _, log = optax_loop(update, theta0, opt.init(theta0), 10, entry, final, "t", progress=False, accept=accept)
    assert any(not e["accepted"] for e in log) and max(e["theta"]["a"] for e in log if e["accepted"]) <= 0.1
    assert max(e["theta"]["a"] for e in log if e["accepted"]) > 0.05  # it got close to the cap by halving
    best, log0 = optax_loop(update, theta0, opt.init(theta0), 10, entry, final, "t", progress=False,
                            accept=accept, backtracks=0)
    assert [e["accepted"] for e in log0] == [True, False] and float(best["a"]) == 0.0


@pytest.mark.parametrize("kill_after", [1, 2, 3, 4, 5, 6])
def test_backtracking_run_resumes_from_any_checkpoint(kill_after):
    opt, update, entry, final, accept, theta0 = _problem(0.3, 0.45)
    _, full = optax_loop(update, theta0, opt.init(theta0), 8, entry, final, "t", progress=False, accept=accept)
    assert sum(not e["accepted"] for e in full) >= 2  # the case exercises rejections
    saved = {}

    def on_step(log, th, s):
        if len(log) == kill_after:
            saved["doc"] = json.loads(json.dumps({"log": log, "theta": {n: float(v) for n, v in th.items()},
                                                  "opt_state": checkpoint_leaves(s)}))
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        optax_loop(update, theta0, opt.init(theta0), 8, entry, final, "t", progress=False, on_step=on_step,
                   accept=accept)
    doc = saved["doc"]
    th = {n: jnp.asarray(v) for n, v in doc["theta"].items()}
    resume = (doc["log"], th, restore_leaves(opt.init(th), doc["opt_state"]))
    _, resumed = optax_loop(update, theta0, opt.init(theta0), 8, entry, final, "t", progress=False, resume=resume,
                            accept=accept)
    assert [e["accepted"] for e in resumed] == [e["accepted"] for e in full]
    np.testing.assert_allclose([e["theta"]["a"] for e in resumed], [e["theta"]["a"] for e in full], rtol=1e-9)


def _guarded_objective():
    """The guarded stand-in with a fall the start already has (tests/test_tune_walk.py)."""
    from tests.test_tune_walk import guarded_stand_in

    return guarded_stand_in(start_fall=True)


def test_guarded_walk_tune_backtracks_at_the_floor():
    """TW.tune with backtracks: every accepted step keeps the start's floor pushes (the
    start's own fall does not block it), the best is the largest k_xi at or below 0.3, and
    the halvings bring it closer to 0.3 than the plain guarded run's best."""
    obj, free, vg = _guarded_objective()
    theta, log = TW.tune(obj, free, steps=12, lr=0.1, progress=False, vg=vg, backtracks=3)
    assert any(not e["accepted"] for e in log)
    assert all(e["theta"]["k_xi"] <= 0.3 for e in log if e["accepted"])
    assert float(theta["k_xi"]) == pytest.approx(max(e["theta"]["k_xi"] for e in log if e["accepted"]))
    _, plain = TW.tune(obj, free, steps=12, lr=0.1, progress=False, vg=vg)
    assert "accepted" not in plain[0]
    assert float(theta["k_xi"]) >= max(e["theta"]["k_xi"] for e in plain if e["floor_falls"] == 1)
    assert set(theta) == set(TW.NAMES)  # the whole theta, frozen leaves too


def test_backtracks_is_checked_and_needs_the_guard(tmp_path):
    obj, free, vg = _guarded_objective()
    for bad in (-1, 1.5, float("nan")):
        with pytest.raises(ValueError, match="^backtracks: .*integer >= 0"):
            TW.tune(obj, free, steps=1, progress=False, vg=vg, backtracks=bad)
    unguarded = obj._replace(config=obj.config._replace(max_drop=None))
    with pytest.raises(ValueError, match="^backtracks: .*max_drop"):
        TW.tune(unguarded, free, steps=1, progress=False, vg=vg, backtracks=2)
    from experiments import tune

    base = ["--backend", "mjx-walk", "--gradient", "smoothed", "--ladder", "0.9", "1.1", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="backtracks: .*--max-drop"):
        tune.main(base + ["--backtracks", "2"])
    with pytest.raises(SystemExit, match="backtracks: .*integer >= 0"):
        tune.main(base + ["--max-drop", "1.5", "--backtracks", "-1"])


def test_backtracking_cli_on_real_rollouts_records_what_it_took_back(tmp_path):
    """The CLI end to end on toro's small setting (one push, 0.3 s, 2 steps, float32): the
    result records the backtracking, every log entry its acceptance, and the chosen params;
    the optional stepping-mix leaf (``--tune-step-vel-mix``) rides along into the log, the
    params and the config, and loads back as the stepping law's mix alone; so does the virtual
    foot's shift (``--tune-foot-shift``), loaded back as the shifted rectangle."""
    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.tune_walk import apply_params, load_params_for
    from experiments import tune

    doc = tune.main(["--backend", "mjx-walk", "--robot", "toro", "--small", "--gradient", "smoothed", "--samples", "1",
                     "--ladder", "0.9", "1.1", "--max-drop", "1.5", "--backtracks", "1", "--validate-directions", "0",
                     "--tune-step-vel-mix", "0.55", "--tune-foot-shift", "0.005", "--float32", "--no-progress",
                     "--out", str(tmp_path)])
    saved = json.load(open(tmp_path / "result.json"))
    bt = saved["config"]["backtracking"]
    assert saved["config"]["backtracks"] == 1 and set(bt) == {"stopped_early", "taken_back"}
    assert all("accepted" in e for e in saved["log"]) and saved["log"][0]["accepted"]
    assert bt["taken_back"] == [i for i, e in enumerate(saved["log"]) if not e["accepted"]]
    assert bt["stopped_early"] == (len(saved["log"]) <= 2)
    assert doc["params"] == saved["params"] and np.isfinite(list(saved["params"].values())).all()
    assert saved["config"]["tune_step_vel_mix_start"] == 0.55 and saved["log"][0]["step_vel_mix"] == pytest.approx(0.55)
    assert 0.0 < saved["params"]["step_vel_mix"] < 1.0 and "step_vel_mix" in saved["log"][-1]["theta"]
    robot = W.load_robot("toro")
    loaded = apply_params(W.default_params(robot), load_params_for(str(tmp_path / "result.json"), robot))
    assert float(loaded.step_vel_mix) == pytest.approx(saved["params"]["step_vel_mix"])
    assert float(loaded.vel_mix) == pytest.approx(saved["params"]["vel_mix"])
    assert saved["config"]["tune_foot_shift_start"] == 0.005 and saved["log"][0]["foot_shift"] == pytest.approx(0.005)
    p = saved["params"]
    assert abs(p["foot_shift"]) < 0.5 * p["foot_length"] and "foot_x" in saved["log"][-1]["theta"]
    x = np.asarray(loaded.gen.foot.vertices)[:, 0]
    assert x.max() == pytest.approx(0.5 * p["foot_length"] + p["foot_shift"], abs=1e-6)
    assert x.min() == pytest.approx(-0.5 * p["foot_length"] + p["foot_shift"], abs=1e-6)
