"""experiments.tune_index: one row per walking tuning run, the numbers read from its files."""

import json

import pytest

from experiments.tune_index import collect, main


def write_run(folder, before, after, held=None, cpu=None, refine="full", stopped_at=None):
    folder.mkdir(parents=True)
    dirs = [0.0, 90.0, 180.0, 270.0]
    doc = {"config": {"robot": {"name": "toro"}, "steps": 20, "dtype": "float32",
                      **({"backtracks": 3, "backtracking": {"stopped_early": True, "taken_back": [1]}}
                         if stopped_at else {})},
           **({"log": [{"step": k} for k in (0, 2, stopped_at)]} if stopped_at else {}),
           "validation": {"directions_deg": dirs, "before": {"ankle+step": before}, "after": {"ankle+step": after},
                          "area_ratio": sum(a * a for a in after) / sum(b * b for b in before), "refine": refine}}
    if held is not None:
        doc["heldout"] = {"area_ratio": held}
    (folder / "result.json").write_text(json.dumps(doc))
    if cpu is not None:
        (folder / "cpu_strict").mkdir()
        (folder / "cpu_strict" / "summary.json").write_text(json.dumps({"validation": {
            "directions_deg": dirs, "before": before, "after": cpu, "area_ratio": 1.5}}))


def test_rows_carry_each_runs_numbers(tmp_path):
    write_run(tmp_path / "b_run", [20, 20, 40, 10], [22, 17, 44, 10], held=0.9, cpu=[20, 20, 40, 6])
    write_run(tmp_path / "a_run" / "run", [20, 20, 40, 10], [20, 20, 40, 10], refine=None)
    (tmp_path / "not_a_run").mkdir()
    (tmp_path / "not_a_run" / "result.json").write_text('{"params": {}}')  # a LIP result: no walking validation
    (tmp_path / "toro").mkdir()
    (tmp_path / "toro" / "result.json").symlink_to("../b_run/result.json")  # the robot's chosen run
    rows = collect(str(tmp_path))
    assert [r["run"] for r in rows] == ["a_run/run", "b_run", "toro = b_run"]
    a, b, chosen = rows
    assert {k: v for k, v in chosen.items() if k != "run"} == {k: v for k, v in b.items() if k != "run"}
    assert a["reading"] == "bisect" and a["worst_ns"] == 0.0 and a["cpu"] is None and a["heldout_ratio"] is None
    assert b["worst_ns"] == -3.0 and b["worst_deg"] == 90.0 and b["heldout_ratio"] == 0.9
    assert b["cpu"]["worst_ns"] == -4.0 and b["cpu"]["worst_deg"] == 270.0 and b["cpu"]["area_ratio"] == 1.5
    out = tmp_path / "INDEX.md"
    main(["--root", str(tmp_path), "--out", str(out)])
    text = out.read_text()
    assert "| `b_run` | toro | 20 | float32 | full |" in text and "-3 N s (90)" in text and "-10.0 %" in text


def test_a_run_stopped_early_shows_its_last_step(tmp_path):
    write_run(tmp_path / "early", [20, 20, 40, 10], [21, 20, 40, 10], stopped_at=12)
    write_run(tmp_path / "full", [20, 20, 40, 10], [21, 20, 40, 10])
    early, full = collect(str(tmp_path))
    assert early["stopped_at"] == 12 and full["stopped_at"] is None
    main(["--root", str(tmp_path), "--out", str(tmp_path / "INDEX.md")])
    text = (tmp_path / "INDEX.md").read_text()
    assert "| `early` | toro | 12 of 20 (stopped) |" in text and "| `full` | toro | 20 |" in text
    # a result made before config.backtracking existed: a backtracking run whose log ends early
    doc = json.loads((tmp_path / "early" / "result.json").read_text())
    del doc["config"]["backtracking"]
    (tmp_path / "early" / "result.json").write_text(json.dumps(doc))
    assert collect(str(tmp_path))[0]["stopped_at"] == 12


def test_a_missing_root_is_named(tmp_path):
    with pytest.raises(ValueError, match="root"):
        collect(str(tmp_path / "nope"))


def test_the_committed_index_is_current(tmp_path):
    """docs/tune_mjx_walk/INDEX.md is what the tool makes of the committed runs (re-run
    `python -m experiments.tune_index` after adding one)."""
    import os

    root = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs", "tune_mjx_walk")
    out = tmp_path / "INDEX.md"
    main(["--root", root, "--out", str(out)])
    with open(os.path.join(root, "INDEX.md")) as f:
        assert f.read() == out.read_text()


def test_a_killed_run_read_on_the_cpu_alone_is_listed(tmp_path):
    """A walking run with no validation of its own (--validate-directions 0), finished from its
    checkpoint (--finish): listed by its CPU re-reading, its steps as the last logged one; the
    same without a CPU reading (nothing read yet) is left out."""
    for name, cpu in (("box", True), ("unread", False)):
        folder = tmp_path / name
        folder.mkdir()
        doc = {"config": {"backend": "mjx-walk", "robot": {"name": "toro"}, "steps": 26, "dtype": "float32",
                          "finished_from_checkpoint": {"logged_steps": 25, "chosen_step": 24}}}
        (folder / "result.json").write_text(json.dumps(doc))
        if cpu:
            (folder / "cpu_strict").mkdir()
            (folder / "cpu_strict" / "summary.json").write_text(json.dumps({"validation": {
                "directions_deg": [0.0, 90.0], "before": [20, 20], "after": [22, 9], "area_ratio": 0.7},
                "heldout": {"directions_deg": [0.0, 90.0], "before": [20, 20], "after": [20, 20], "area_ratio": 1.0}}))
    (row,) = collect(str(tmp_path))
    assert row["run"] == "box" and row["killed_at"] == 24 and row["area_ratio"] is None and row["worst_ns"] is None
    assert row["cpu"]["worst_ns"] == -11.0 and row["cpu"]["heldout_ratio"] == 1.0
    main(["--root", str(tmp_path), "--out", str(tmp_path / "INDEX.md")])
    text = (tmp_path / "INDEX.md").read_text()
    assert "| `box` | toro | 24 of 26 (killed; --finish) | float32 | none (CPU only) |  |  |  | -30.0 %, -11 N s (90); held out +0.0 % |" in text
