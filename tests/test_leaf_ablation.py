"""experiments.leaf_ablation's variants, strict reading and option checks (no rollouts; the
runner is tested on the shared walk in test_mjx_walk.py)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from experiments.impulse_scan import strict_reading
from experiments.leaf_ablation import ablation_variants, main

LEAVES = ("foot_length", "foot_width", "k_xi", "vel_mix", "k_rot", "sw_frac", "replan")


@given(st.lists(st.floats(0.01, 10.0), min_size=len(LEAVES) + 1, max_size=len(LEAVES) + 1),
       st.lists(st.floats(11.0, 20.0), min_size=len(LEAVES) + 1, max_size=len(LEAVES) + 1))
def test_each_variant_changes_exactly_its_leaf(tv, uv):
    keys = (*LEAVES, "d_rot")
    tuned, untuned = dict(zip(keys, tv)), dict(zip(keys, uv))  # every tuned value differs from its untuned one
    v = ablation_variants(tuned, untuned)
    assert v["tuned"] == tuned and v["untuned"] == untuned
    assert len(v) == 2 + 2 * len(LEAVES)
    for leaf in LEAVES:
        moved = {leaf, "d_rot"} if leaf == "k_rot" else {leaf}
        a, b = v[f"tuned, {leaf} untuned"], v[f"untuned, {leaf} tuned"]
        assert {k for k in keys if a[k] != tuned[k]} == moved
        assert {k for k in keys if b[k] != untuned[k]} == moved
        assert all(a[k] == untuned[k] for k in moved) and all(b[k] == tuned[k] for k in moved)


def test_a_leaf_the_untuned_set_lacks_stays_tuned():
    v = ablation_variants({"k_xi": 4.0, "replan": 0.8}, {"k_xi": 3.0})
    assert "tuned, replan untuned" not in v and v["untuned"] == {"k_xi": 3.0, "replan": 0.8}


def test_the_untuned_walk_has_every_optional_leaf_of_the_run():
    """A run that tuned ``replan`` / ``step_vel_mix`` is ablated against the paper's walk
    (replan 0) and the untuned stepping mix (toro: the untuned vel_mix; the G1: its file's 0),
    not against the tuned values left in the untuned variant."""
    from dcmjax.robots import load_robot
    from experiments.leaf_ablation import untuned_params

    toro = load_robot("toro")
    plain = untuned_params(toro, {"k_xi": 4.0})
    assert "replan" not in plain and "step_vel_mix" not in plain
    u = untuned_params(toro, {"k_xi": 4.0, "replan": 0.8, "step_vel_mix": 0.6})
    assert u["replan"] == 0.0 and u["step_vel_mix"] == u["vel_mix"] == 0.5
    v = ablation_variants({**u, "replan": 0.8, "step_vel_mix": 0.6, "k_xi": 4.0}, u)
    assert v["untuned"]["step_vel_mix"] == 0.5 and v["tuned, step_vel_mix untuned"]["step_vel_mix"] == 0.5
    shifted = untuned_params(toro, {"k_xi": 4.0, "foot_shift": 0.015})
    assert shifted["foot_shift"] == 0.0 and "foot_shift" not in plain  # the untuned foot is centred
    v = ablation_variants({**shifted, "foot_shift": 0.015}, shifted)
    assert v["untuned"]["foot_shift"] == 0.0 and v["untuned, foot_shift tuned"]["foot_shift"] == 0.015


@given(st.lists(st.booleans(), min_size=1, max_size=30))
def test_strict_reading_is_the_last_impulse_before_the_first_fall(ok):
    imp = 10.0 + np.arange(len(ok))
    got = strict_reading(imp, ok)
    if all(ok):
        assert got == imp[-1]
    else:
        k = ok.index(False)
        assert got == imp[0] - 1.0 if k == 0 else got == imp[k - 1]
        assert all(o for i, o in zip(imp, ok) if i <= got)


def test_bad_options_are_named_before_anything_runs(tmp_path):
    run = "docs/tune_mjx_walk/toro_guard6_gpu/result.json"
    for argv, field in ((["--run", run, "--direction", "90", "--impulses", "9", "5", "1"], "impulses"),
                        (["--run", run, "--direction", "nan", "--impulses", "1", "3", "1"], "direction"),
                        (["--run", run, "--direction", "90", "--impulses", "1", "3", "1", "--strategy", "x"], "strategy"),
                        (["--run", run, "--direction", "90", "--impulses", "1", "3", "1", "--backend", "lip"], "backend"),
                        (["--run", run, "--direction", "90", "--impulses", "1", "3", "1", "--params", run], "params"),
                        (["--run", str(tmp_path / "missing.json"), "--direction", "90", "--impulses", "1", "3", "1"], "run")):
        with pytest.raises(ValueError, match=field):
            main(argv)
    (tmp_path / "big.json").write_text('{"params": {"foot_length": 5.0, "foot_width": 0.05}}')
    with pytest.raises(ValueError, match="run"):
        main(["--run", str(tmp_path / "big.json"), "--direction", "90", "--impulses", "1", "3", "1"])
