"""``python -m experiments.tune_index [--root docs/tune_mjx_walk] [--out INDEX.md]``: one table of
every walking tuning run under a folder (each ``result.json`` of ``experiments.tune --backend
mjx-walk``, at most two levels down): robot, steps (for a run the backtracking stopped early, the
last step it took of those configured; for a run a time limit killed and ``--finish`` wrote, the last
step it logged), precision, how the validation sweep read
(bisected or strict), the Fig. 5 area ratio and the worst direction's change, the held-out
gait's area ratio, and a CPU re-reading where the run's folder has one (``cpu_strict/summary.json``).
A run with no validation sweep of its own (``--validate-directions 0``) is listed by its CPU re-reading
alone. A ``result.json`` that is a link (``<robot>/result.json``, the robot's chosen run) is listed as
such, with the run it points to. Printed, and written as Markdown to ``--out`` (default ``ROOT/INDEX.md``)."""

from __future__ import annotations

import argparse
import glob
import json
import os
import sys

import numpy as np


def run_row(path: str, root: str) -> dict | None:
    """The index row of one result.json (None where it holds no walking validation)."""
    try:
        doc = json.load(open(path))
    except (OSError, ValueError):
        return None
    v = doc.get("validation")
    cfg = doc.get("config") or {}
    has_v = isinstance(v, dict) and "before" in v
    if not has_v and cfg.get("backend") != "mjx-walk":
        return None
    robot = cfg.get("robot")
    robot = robot.get("name") if isinstance(robot, dict) else robot
    held = doc.get("heldout") or {}
    folder = os.path.dirname(os.path.realpath(path))
    run = os.path.relpath(os.path.dirname(path), root)
    if os.path.islink(path):
        run = f"{run} = {os.path.relpath(folder, os.path.realpath(root))}"
    cpu = cpu_held = None
    cand = os.path.join(folder, "cpu_strict", "summary.json")
    if os.path.isfile(cand):
        summary = json.load(open(cand))
        cpu, cpu_held = summary.get("validation"), summary.get("heldout")
    if not has_v and cpu is None:  # a walking run read nowhere yet
        return None
    # a run the backtracking stopped early: its last step taken (results made before
    # config.backtracking existed: a backtracking run whose log ends before its steps)
    stopped_at, log = None, doc.get("log") or []
    if log and cfg.get("backtracks") is not None:
        last = max(int(e["step"]) for e in log)
        if (cfg.get("backtracking") or {}).get("stopped_early", last < (cfg.get("steps") or 0)):
            stopped_at = last
    fin = cfg.get("finished_from_checkpoint")  # a run its time limit killed, finished with --finish
    return {"run": run, "robot": robot, "steps": cfg.get("steps"), "stopped_at": stopped_at, "dtype": cfg.get("dtype"),
            "killed_at": None if fin is None else int(fin["logged_steps"]) - 1,
            "reading": (v.get("refine") or "bisect") if has_v else "none (CPU only)",
            "area_ratio": v.get("area_ratio") if has_v else None,
            **(worst_of(v) if has_v else {"worst_ns": None, "worst_deg": None}),
            "heldout_ratio": held.get("area_ratio"),
            "cpu": None if cpu is None else {"area_ratio": cpu["area_ratio"], **worst_of(cpu),
                                             "heldout_ratio": None if cpu_held is None else cpu_held["area_ratio"]}}


def worst_of(v: dict) -> dict:
    """The worst direction's change [N s] and the direction [deg] of a before/after record."""
    before = np.asarray(v["before"]["ankle+step"] if isinstance(v["before"], dict) else v["before"], float)
    after = np.asarray(v["after"]["ankle+step"] if isinstance(v["after"], dict) else v["after"], float)
    d = after - before
    k = int(np.argmin(d))
    return {"worst_ns": float(d[k]), "worst_deg": float(np.asarray(v["directions_deg"], float)[k])}


def collect(root: str) -> list:
    """Every run's row under ``root``, sorted by robot and run (ValueError naming ``root``)."""
    if not os.path.isdir(root):
        raise ValueError(f"root: no folder {root}")
    paths = glob.glob(os.path.join(root, "*", "result.json")) + glob.glob(os.path.join(root, "*", "*", "result.json"))
    rows = [r for r in (run_row(p, root) for p in sorted(paths)) if r is not None]
    return sorted(rows, key=lambda r: (str(r["robot"]), r["run"]))


def markdown(rows: list) -> str:
    pct = lambda x: "" if x is None else f"{100 * (x - 1):+.1f} %"
    worst = lambda r: "" if r["worst_ns"] is None else f"{r['worst_ns']:+.0f} N s ({r['worst_deg']:g})"
    lines = ["| run | robot | steps | precision | reading | Fig. 5 area | worst direction | held out | CPU re-reading |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        cpu = "" if r["cpu"] is None else f"{pct(r['cpu']['area_ratio'])}, {worst(r['cpu'])}" + (
            "" if r["cpu"]["heldout_ratio"] is None else f"; held out {pct(r['cpu']['heldout_ratio'])}")
        steps = r["steps"] if r.get("stopped_at") is None else f"{r['stopped_at']} of {r['steps']} (stopped)"
        if r.get("killed_at") is not None:
            steps = f"{r['killed_at']} of {r['steps']} (killed; --finish)"
        lines.append(f"| `{r['run']}` | {r['robot']} | {steps} | {r['dtype']} | {r['reading']} | "
                     f"{pct(r['area_ratio'])} | {worst(r)} | {pct(r['heldout_ratio'])} | {cpu} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> list:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--root", default="docs/tune_mjx_walk")
    ap.add_argument("--out", default=None, help="Markdown file (default ROOT/INDEX.md; '' to only print)")
    a = ap.parse_args(argv)
    rows = collect(a.root)
    text = ("# Walking tuning runs\n\nMade by `python -m experiments.tune_index`; strict readings are "
            "`--refine full` (every 1 N s level), bisected ones may miss a fall below the boundary.\n\n" + markdown(rows))
    print(markdown(rows), end="")
    out = os.path.join(a.root, "INDEX.md") if a.out is None else a.out
    if out:
        with open(out, "w") as f:
            f.write(text)
    return rows


if __name__ == "__main__":
    try:
        main()
    except ValueError as e:
        sys.exit(f"error: {e}")
