"""The LIP simulator and the push sweep: recovery, strategies, bound, resume."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from dcmjax import capture
from dcmjax.sim import LipSweepBackend, Push, lip_rollout
from dcmjax.sweep import SweepConfig, run_sweep

CFG = SweepConfig(directions=4, max_impulse=64.0, coarse_step=8.0, resolution=2.0, chunk=64)


@pytest.fixture(scope="session")
def backend():
    return LipSweepBackend(chunk=CFG.chunk, settle=2.5)


@pytest.fixture(scope="session")
def swept(backend, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    return run_sweep(CFG, backend, str(out)), out


def test_zero_push_recovers_without_moving_footsteps(backend):
    r = backend.evaluate(np.array([0.0, 1.0]), np.zeros(2), np.zeros(2))
    assert r["recovered"].all()
    assert np.all(r["max_footstep_change"] < 1e-9)  # zero up to rounding of the touchdown commit


def test_stepping_off_never_moves_footsteps(backend):
    r = backend.evaluate(np.zeros(4), np.deg2rad([0, 90, 180, 270]), np.full(4, 40.0))
    assert np.all(r["max_footstep_change"] < 1e-9)  # zero up to rounding of the touchdown commit
    r_on = backend.evaluate(np.ones(4), np.deg2rad([0, 90, 180, 270]), np.full(4, 20.0))
    assert (r_on["max_footstep_change"] > 0.01).all()


def test_stepping_at_least_ankle_and_below_bound(swept):
    res, _ = swept
    assert np.all(res["ankle+step"] >= res["ankle"])
    assert res["ankle+step"][2] >= 1.5 * res["ankle"][2]  # backward: stepping helps a lot
    bound = np.asarray(capture.sweep_bound(res["directions_deg"]))
    # the sweep is resolved to CFG.resolution; it may not exceed the analytic bound
    assert np.all(res["ankle+step"] <= bound + 1e-9), (res["ankle+step"], bound)
    assert np.all(res["ankle"] <= bound + 1e-9)
    assert res["ankle+step"][1] > res["ankle+step"][3]  # left above right in right stance


class _Killed(Exception):
    pass


class _DiesAfter:
    """A backend that is killed after ``n`` batched calls."""

    def __init__(self, inner, n):
        self.inner, self.n = inner, n

    def evaluate(self, *a):
        if self.n == 0:
            raise _Killed()
        self.n -= 1
        return self.inner.evaluate(*a)


def test_resumed_sweep_equals_uninterrupted(swept, backend, tmp_path):
    res, _ = swept
    cfg = SweepConfig(**{**CFG.__dict__, "chunk": 16})
    with pytest.raises(_Killed):
        run_sweep(cfg, _DiesAfter(backend, 2), str(tmp_path))
    saved = len(open(tmp_path / "cells.jsonl").read().splitlines()) - 1
    assert saved == 32  # two chunks were written before the kill
    counter = _DiesAfter(backend, 10**9)
    res2 = run_sweep(cfg, counter, str(tmp_path))
    for s in cfg.strategies:
        np.testing.assert_array_equal(res2[s], res[s])
    total = len(open(tmp_path / "cells.jsonl").read().splitlines()) - 1
    assert total == len(res["cells"])  # nothing evaluated twice


def test_bad_sweep_input():
    for kw, field in (({"directions": 0}, "directions"), ({"resolution": -1.0}, "resolution"),
                      ({"coarse_step": 100.0}, "coarse_step"), ({"strategies": ("hip",)}, "strategies")):
        with pytest.raises(ValueError, match=field):
            SweepConfig(**kw).validate()
    with pytest.raises(ValueError, match="push_time"):
        LipSweepBackend(push_time=0.7)
    with pytest.raises(ValueError, match="push_step"):
        LipSweepBackend(push_step=2)


def test_non_finite_rollout_is_a_fall_and_leaves_others_alone(backend):
    p = backend.params
    f = jax.jit(jax.vmap(lambda j: lip_rollout(p, backend.feet, Push(jnp.float32(0.0), j, jnp.float32(backend.t_push), jnp.float32(0.1)),
                                                 300, state0=backend.state0, k0=backend.k0)[0]))
    r = f(jnp.array([5.0, jnp.nan, 1e30], jnp.float32))
    rec = np.asarray(r.recovered)
    assert not rec[1] and not rec[2]
    r1 = f(jnp.array([5.0, 5.0, 5.0], jnp.float32))
    np.testing.assert_array_equal(np.asarray(r.max_xi_error)[0], np.asarray(r1.max_xi_error)[0])


def test_several_pushes_add_their_forces():
    """A Push of (k,) fields is k pushes: the force at t is the sum of those acting then."""
    pushes = [Push(0.3, 12.0, 0.5, 0.1), Push(2.0, 30.0, 0.55, 0.2), Push(-1.0, 5.0, 2.0, 0.05)]
    both = Push(*(jnp.asarray([getattr(p, f) for p in pushes]) for f in Push._fields))
    for t in np.linspace(0.0, 2.2, 45):
        want = sum(np.asarray(p.force(t)) for p in pushes)
        np.testing.assert_allclose(np.asarray(both.force(t)), want, atol=1e-12)
    np.testing.assert_allclose(np.asarray(pushes[1].force(0.6)), 150.0 * np.array([np.cos(2.0), np.sin(2.0)]))


def test_coarse_levels_in_passes_give_the_same_sweep_with_fewer_rollouts(swept, backend):
    """coarse_group > 0 skips the coarse levels above each pair's first failure: the same
    numbers, fewer cells (the fingerprint ignores it, so both share a resume file)."""
    res, _ = swept
    for g in (1, 3):
        res_g = run_sweep(SweepConfig(**{**CFG.__dict__, "coarse_group": g}), backend)
        for s in CFG.strategies:
            np.testing.assert_array_equal(res_g[s], res[s])
            np.testing.assert_array_equal(res_g[s + ":saturated"], res[s + ":saturated"])
        assert len(res_g["cells"]) < len(res["cells"])
        assert set(res_g["cells"]) <= set(res["cells"])
    with pytest.raises(ValueError, match="coarse_group"):
        SweepConfig(coarse_group=-1).validate()


def test_split_batches_cover_every_cell_once_in_order():
    from dcmjax.sim.common import evaluate_in_chunks, split_pieces

    assert split_pieces(200, 64) == [64, 64, 64, 8]
    assert split_pieces(64, 64) == [64] and split_pieces(63, 64) == [63] and split_pieces(0, 64) == []
    calls = []

    def run_chunk(a, b, k):
        calls.append(len(a))
        return {"sum": (a + b)[:k], "k": np.full(k, k)}

    a, b = np.arange(1000.0), np.arange(1000.0) * 10
    size = lambda k: max(64, 1 << (k - 1).bit_length())
    for split in (0, 64):
        for workers in (1, 3):  # pieces from threads: the same cells, in order
            calls.clear()
            out = evaluate_in_chunks(run_chunk, (a, b), 600, size, split, workers)
            np.testing.assert_array_equal(out["sum"], a + b)
            padded = sum(calls)
            assert padded == (1024 + 512 if split == 0 else 64 * 10 + 64 * 7), calls
            assert split == 0 or set(calls) == {64}, calls


def test_lip_pieces_from_threads_give_the_sequential_results(backend):
    """The LIP backend's CPU plan runs the pieces of a batch side by side from threads (where
    the devices leave cores idle): every cell's outcome as when run one after another."""
    n = 150  # three pieces of 64, the last one padded
    cols = [np.tile([0.0, 1.0], n // 2), np.linspace(0.0, 2 * np.pi, n), np.linspace(0.0, 50.0, n)]
    saved = backend.workers, backend.split_batches
    results = {}
    try:
        backend.split_batches = True
        for workers in (1, 3):
            backend.workers = workers
            results[workers] = backend.evaluate(*cols)
    finally:
        backend.workers, backend.split_batches = saved
    assert 0 < results[1]["recovered"].sum() < n
    for key in results[1]:
        np.testing.assert_array_equal(results[1][key], results[3][key], err_msg=key)


def test_level_piece_makes_one_level_the_fewest_equal_calls():
    from hypothesis import given, strategies as st

    from dcmjax.sim.common import level_piece

    assert level_piece(72, 2) == 80 and level_piece(300, 2) == 112 and level_piece(48, 2) == 48
    assert level_piece(1, 1) == 8

    @given(st.integers(1, 5000), st.integers(1, 8), st.integers(1, 256), st.integers(1, 16))
    def check(n, devices, per_device, align):
        piece = level_piece(n, devices, per_device, align)
        step, cap = align * devices, per_device * devices
        assert piece % step == 0
        calls = -(-n // piece)
        assert calls <= -(-n // cap)  # as few calls as the per-device cap allows
        assert piece <= -(-cap // step) * step  # within the cap (up to the alignment)
        assert calls * piece - n < calls * step  # padding: less than one alignment step a call

    check()
    with pytest.raises(ValueError, match="level_piece"):
        level_piece(0, 2)


def test_lip_pieces_of_another_size_pad_to_one_shape_and_agree(backend):
    """``piece`` cuts a batch into pieces all padded to that size (one compiled shape), with
    every cell's outcome as with the default pieces of 64."""
    n = 100
    cols = [np.tile([0.0, 1.0], n // 2), np.linspace(0.0, 2 * np.pi, n), np.linspace(0.0, 50.0, n)]
    saved = backend.split_batches, backend.piece, backend._run
    shapes = []

    class Spy:
        n_devices = saved[2].n_devices

        def __call__(self, params, *cols):
            shapes.append(cols[0].shape[0])
            return saved[2](params, *cols)

    try:
        backend.split_batches = True
        ref = backend.evaluate(*cols)
        backend.piece, backend._run = 48, Spy()
        out = backend.evaluate(*cols)
    finally:
        backend.split_batches, backend.piece, backend._run = saved
    assert shapes == [48, 48, 48]  # 48 + 48 + 4 padded to 48
    for key in ("recovered", "t_fall"):  # the outcome: the same cell for cell
        np.testing.assert_array_equal(ref[key], out[key], err_msg=key)
    for key in set(ref) - {"recovered", "t_fall"}:
        # the diagnostics to an ulp or two: XLA may compile another batch size with other
        # roundings (seen: 1 of 100 cells 1 ulp apart in float64)
        np.testing.assert_allclose(ref[key], out[key], rtol=1e-13, atol=0, err_msg=key)


class _Threshold:
    """A monotone backend: recovers below a per-(strategy, direction) threshold; counts calls."""

    def __init__(self, seed):
        self.thr = np.random.default_rng(seed).uniform(0.0, 70.0, (2, 8))
        self.calls = 0

    def evaluate(self, stepping, directions, impulses):
        self.calls += 1
        d = np.round(np.rad2deg(directions) / 45.0).astype(int) % 8
        ok = impulses < self.thr[stepping.astype(int), d]
        z = np.zeros(len(impulses))
        return {"recovered": ok, "t_fall": np.where(ok, np.inf, 1.0), "max_xi_error": z, "max_footstep_change": z}


@pytest.mark.parametrize("seed", range(5))
def test_dense_refinement_gives_the_bisection_maxima_in_two_calls(seed):
    base = SweepConfig(directions=8, max_impulse=64.0, coarse_step=8.0, resolution=1.0, chunk=10**6)
    a, b = _Threshold(seed), _Threshold(seed)
    r_bis = run_sweep(base, a)
    r_dense = run_sweep(dataclasses.replace(base, refine="dense"), b)
    for s in base.strategies:
        np.testing.assert_array_equal(r_bis[s], r_dense[s])
        # the exact answer: the largest resolution level below the threshold (or the cap)
        want = np.minimum(np.ceil(a.thr[base.strategies.index(s)] / 1.0) - 1.0, 64.0)
        np.testing.assert_array_equal(r_dense[s], want)
    assert b.calls == 2 and a.calls == 1 + 3  # coarse pass + one dense pass vs coarse + log2(8) bisections


class _Bar:
    def __init__(self, total):
        self.total, self.n, self.postfix = total, 0, ""

    def update(self, n):
        self.n += n

    def set_postfix_str(self, s):
        self.postfix = s

    def close(self):
        pass


@pytest.mark.parametrize("refine, group", [("bisect", 0), ("bisect", 3), ("dense", 0), ("dense", 4)])
def test_progress_total_is_right_from_the_start(refine, group):
    bars = []

    def factory(total):
        bars.append(_Bar(total))
        return bars[-1]

    cfg = SweepConfig(directions=8, max_impulse=64.0, coarse_step=8.0, resolution=1.0, coarse_group=group,
                      refine=refine)
    run_sweep(cfg, _Threshold(1), None, factory)
    (bar,) = bars
    assert bar.n == bar.total and "rollouts/s" in bar.postfix


def test_phase_map_slice_equals_the_fig5_sweep(tmp_path):
    """Push times batched in one sweep: the 0.05 s slice is the Fig. 5 sweep's result, and a
    push in the double support gets its own (smaller-bound) row; resumes from cells.jsonl."""
    from experiments import fig5_polar_sweep, push_phase_map

    common = ["--backend", "lip", "--directions", "4", "--resolution", "2", "--settle", "2.5", "--no-progress"]
    fig5 = fig5_polar_sweep.main(common + ["--out", str(tmp_path / "f5")])
    pm = push_phase_map.main(common + ["--push-times", "0.05,0.55", "--out", str(tmp_path / "pm")])
    assert pm["push_times_s"] == [0.05, 0.55] and pm["fig5_slice"] == 0
    for s in ("ankle", "ankle+step"):
        assert pm["max_push_ns"][s][0] == fig5["max_push_ns"][s]
        assert len(pm["max_push_ns"][s][1]) == 4
    assert (tmp_path / "pm" / "heatmap_ankle_step.png").exists() and (tmp_path / "pm" / "polar_slices.png").exists()
    again = push_phase_map.main(common + ["--push-times", "0.05,0.55", "--out", str(tmp_path / "pm")])
    assert again["max_push_ns"] == pm["max_push_ns"] and again["config"]["timing"]["calls"] == 0


def test_fig5_row_finds_the_fig5_push_time_in_the_map():
    from experiments.push_phase_map import fig5_row

    assert fig5_row([0.0, 0.05, 0.1], 0.05) == 1
    assert fig5_row([round(t, 6) for t in np.arange(12) * 0.6 / 12], 0.05) == 1  # --phases 12 over 0.6 s
    assert fig5_row([0.0, 0.1], 0.05) is None
    assert fig5_row([0.244, 0.25, 0.256], 0.25) == 1  # --push-time 0.25 (the held-out setting)


def test_stumble_option_reaches_the_generator_and_is_refused_where_nothing_steps(tmp_path):
    from experiments import fig5_polar_sweep as F
    from experiments.robot_args import resolve

    for flag, want in ((None, 1.0), ("0", 0.0), ("1", 1.0)):  # the LIP default: eq. (28) on
        a = F.parse(["--backend", "lip", "--out", str(tmp_path)] + ([] if flag is None else ["--stumble", flag]))
        resolve(a)
        assert float(F.lip_params_from_args(a).gen.stumble) == want
    with pytest.raises(SystemExit):  # argparse: only 0 or 1
        F.parse(["--stumble", "2", "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="stumble: the standing robot"):
        F.main(["--backend", "mjx", "--mjx-standing", "--stumble", "1", "--directions", "4",
                "--out", str(tmp_path / "mjx"), "--no-progress"])


def test_impulse_scan_agrees_with_the_sweep_where_recovery_is_monotone(capsys):
    from experiments import impulse_scan

    # the paper's LIP setting, forward: Fig. 5's ankle + stepping maximum is 30 N s
    impulses, ok = impulse_scan.main(["--backend", "lip", "--direction", "0", "--impulses", "28", "33", "1"])
    assert list(impulses) == [28, 29, 30, 31, 32] and list(ok) == [True, True, True, False, False]
    assert "first failure 31.0 N s, largest recovered 30.0 N s; monotone" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="impulses: need"):
        impulse_scan.main(["--direction", "0", "--impulses", "5", "1", "1"])


def test_full_refinement_reports_the_last_impulse_before_the_first_failure():
    class NonMonotone:  # like the walking toro at 45 degrees: falls at 20-23, recovers again at 24-32
        def evaluate(self, stepping, directions, impulses):
            j = np.asarray(impulses)
            return {"recovered": (j < 20) | ((j >= 24) & (j < 33))}

    base = dict(directions=2, max_impulse=48.0, coarse_step=8.0, resolution=1.0, strategies=("ankle+step",))
    res = {r: run_sweep(SweepConfig(refine=r, **base), NonMonotone()) for r in ("bisect", "dense", "full")}
    # the coarse grid 0, 8, ..., 48 never probes 20-23: bisection and the dense plan find 32
    assert list(res["bisect"]["ankle+step"]) == [32.0, 32.0] == list(res["dense"]["ankle+step"])
    assert list(res["full"]["ankle+step"]) == [19.0, 19.0]  # every impulse up to 19 recovers
    for r in res.values():  # the largest recovery evaluated shows the non-monotone part
        assert list(r["ankle+step:largest_recovered"]) == [32.0, 32.0]
    assert len(res["full"]["cells"]) == 2 * 49  # one pass over every level of every cell

    class Monotone:
        def evaluate(self, stepping, directions, impulses):
            return {"recovered": np.asarray(impulses) < 27.5}

    same = {r: run_sweep(SweepConfig(refine=r, **base), Monotone())["ankle+step"] for r in ("bisect", "dense", "full")}
    assert list(same["bisect"]) == list(same["dense"]) == list(same["full"]) == [27.0, 27.0]
    with pytest.raises(ValueError, match="refine"):
        SweepConfig(refine="thorough").validate()


def test_a_changed_params_file_is_swept_afresh_not_resumed(tmp_path):
    """A tuner writes its result to the same path every run: the sweep's fingerprint holds the
    parameters themselves, so a rerun after the file changed does not resume the old cells."""
    import json

    from experiments import fig5_polar_sweep

    params = tmp_path / "result.json"
    common = ["--backend", "lip", "--directions", "2", "--max-impulse", "16", "--coarse-step", "8",
              "--resolution", "4", "--settle", "1.0", "--params", str(params), "--no-progress",
              "--out", str(tmp_path / "sweep")]
    fingerprint = lambda: json.loads(open(tmp_path / "sweep" / "cells.jsonl").readline())["fingerprint"]
    params.write_text(json.dumps({"params": {"foot_length": 0.10, "foot_width": 0.06, "k_xi": 3.0}}))
    first = fig5_polar_sweep.main(common)
    assert first["config"]["params"] == {"file": str(params), "values": {"foot_length": 0.10, "foot_width": 0.06,
                                                                          "k_xi": 3.0}}
    assert first["config"]["timing"]["calls"] > 0
    assert first["config"]["dtype"] == ("float64" if jax.config.jax_enable_x64 else "float32")
    fp1 = fingerprint()
    again = fig5_polar_sweep.main(common)  # unchanged file: resumed, nothing evaluated again
    assert again["config"]["timing"]["calls"] == 0 and fingerprint() == fp1
    params.write_text(json.dumps({"params": {"foot_length": 0.02, "foot_width": 0.02, "k_xi": 1.0}}))
    changed = fig5_polar_sweep.main(common)
    assert changed["config"]["timing"]["calls"] > 0 and fingerprint() != fp1
    assert changed["config"]["params"]["values"]["foot_length"] == 0.02


def test_the_bounds_wait_for_a_backend_that_says_when_its_programs_are_traced(tmp_path, monkeypatch):
    """A backend with a ``traced`` event (the staged MJX rollouts set it once their programs
    are traced): the CLI computes the bounds after it, not beside the tracing; one that never
    sets it (every cell resumed, or a failed call) does not keep the CLI waiting."""
    import threading

    from experiments import fig5_polar_sweep as F

    seen, make, bounds = [], F.make_backend, F.cached_bounds

    def with_event(*args):
        backend = make(*args)
        backend.traced = threading.Event()  # a LIP backend: never set by it
        evaluate = backend.evaluate
        backend.evaluate = lambda *cols: (seen.append("call"), evaluate(*cols))[1]
        return backend

    monkeypatch.setattr(F, "make_backend", with_event)
    monkeypatch.setattr(F, "cached_bounds", lambda *args: (seen.append("bounds"), bounds(*args))[1])
    common = ["--backend", "lip", "--directions", "2", "--max-impulse", "16", "--coarse-step", "8",
              "--resolution", "4", "--settle", "1.0", "--no-progress", "--out", str(tmp_path)]
    first = F.main(common)
    assert seen[-1] == "bounds" and seen.count("call") == first["config"]["timing"]["calls"] > 0
    seen.clear()
    again = F.main(common)  # resumed: no call, the bounds still come
    assert seen == ["bounds"] and again["bound_ns"] == first["bound_ns"]
