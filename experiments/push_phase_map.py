"""The push-phase map: maximum recoverable push per direction x the moment in the step the push
comes (Fig. 5 is the 0.05 s slice of it).

    python -m experiments.push_phase_map --backend lip|mjx [--robot R] --directions N
        (--phases M | --push-times t1,t2,...) [--no-progress] --out DIR

Push start times are relative to the start of the pushed (right-stance) single support:
[0, T_SS) is that single support, [T_SS, T_SS + T_DS) the double support after it.
``--phases M`` takes M times evenly over [0, T_SS + T_DS). Every push time, direction,
strategy and impulse level goes through the same batched passes of one sweep
(:func:`dcmjax.sweep.run_sweep` with ``push_times``), so on a GPU the whole coarse grid is one
call. Every other option is the Fig. 5 sweep's (``fig5_polar_sweep --help``).

Writes DIR/results.json (``push_times_s``, ``directions_deg``, ``max_push_ns`` as
``{strategy: [[N s per direction] per push time]}``, ``saturated``, ``fig5_slice``: the index
of the push time of the Fig. 5 sweep with the same options (``--push-time``, 0.05 s by default)
where the map has it, else null; the configuration, the robot and the timing), DIR/results.csv,
DIR/heatmap_<strategy>.png (push time x direction; the Fig. 5 slice outlined),
DIR/polar_slices.png (the Fig. 5 slice drawn bold) and DIR/cells.jsonl (a killed run restarted
with the same options resumes from it).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from experiments.fig5_polar_sweep import (TimedBackend, build_parser, drop_unset_options, enable_compilation_cache,
                                          make_backend, prefix_note, sweep_config)
from experiments.robot_args import resolve
from experiments.startup import exit_now, start_device


def parse(argv=None):
    ap = build_parser(__doc__)
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--phases", type=int, help="number of push times evenly over the step [0, T_SS + T_DS)")
    g.add_argument("--push-times", help="comma list of push start times [s] into the pushed single support")
    ap.set_defaults(out="out/push_phase_map", directions=24)
    return ap.parse_args(argv)


def push_times_of(a) -> list:
    """The push times [s] of ``--phases`` / ``--push-times`` (ValueError naming the option)."""
    period = a.t_ss + a.t_ds
    if a.phases is not None:
        if a.phases < 1:
            raise ValueError(f"phases: must be >= 1, got {a.phases}")
        return [round(float(t), 6) for t in np.arange(a.phases) * period / a.phases]
    try:
        times = [float(t) for t in a.push_times.split(",") if t.strip()]
    except ValueError:
        raise ValueError(f"push_times: a comma list of numbers, got {a.push_times!r}") from None
    if not times or any(not 0 <= t < period for t in times):
        raise ValueError(f"push_times: each must lie in [0, {period:g}) s (T_SS + T_DS), got {a.push_times!r}")
    return sorted(set(times))


def main(argv=None):
    a = parse(argv)
    enable_compilation_cache()  # before jax's first compilation (and dcmjax's import)
    start_device(with_mujoco=a.backend == "mjx", deterministic=a.deterministic)
    from dcmjax.sweep import run_sweep

    strategies = tuple(s.strip() for s in a.strategies.split(",") if s.strip())
    try:
        robot = resolve(a, default_robot="toro" if a.backend == "mjx" else None)
        times = push_times_of(a)
        a.push_times_list = times
        fig5_time = a.push_time  # the Fig. 5 sweep's push time with these options (--push-time)
        cfg = sweep_config(a, strategies).validate()
        if a.mjx_standing:
            raise ValueError("mjx_standing: the phase map pushes the walking robot")
        a.push_time = times[0]
        t0 = time.perf_counter()
        backend = make_backend(a, robot, push_times=times)
    except ValueError as e:
        sys.exit(f"error: {e}")
    progress = None
    if not a.no_progress:
        from tqdm import tqdm

        progress = lambda total: tqdm(total=total, desc=f"{a.backend} phase map", unit="pass")
    extra = {k: (list(v) if isinstance(v, tuple) else v) for k, v in vars(a).items()
             if k not in ("out", "no_progress", "chunk", "coarse_group", "pad_batches", "robot", "mjcf", "refine",
                          "one_shape", "push_time", "push_times", "phases", "push_times_list",
                          "rollout_plan")}
    extra["robot"] = robot.describe() if robot is not None else {"name": "paper"}
    extra["push_times_s"] = times
    drop_unset_options(extra, a)
    timed = TimedBackend(backend)
    t_setup = time.perf_counter() - t0
    res = run_sweep(cfg, timed, a.out, progress, fingerprint={"backend_config": extra}, push_times=times)
    wall = time.perf_counter() - t0
    timing = dict(timed.summary(), setup_s=t_setup, wall_s=wall, **getattr(backend, "prefix_summary", dict)())
    doc = write_map(a.out, cfg, res, times, {**extra, "timing": timing}, fig5_slice=fig5_row(times, fig5_time))
    draw_map(a.out, doc, a.t_ss, title=f"{a.backend.upper()}, {extra['robot']['name']}")
    print(f"\nwall time {wall:.1f} s (set-up {t_setup:.1f} s; {timed.describe()}{prefix_note(timing)}); "
          f"wrote {a.out}/results.json, results.csv, heatmap_*.png, polar_slices.png")
    print(f"{'push [s]':>8} " + " ".join(f"{s + ' min/mean':>20}" for s in strategies))
    for k, t in enumerate(times):
        row = " ".join(f"{min(doc['max_push_ns'][s][k]):9.0f} /{np.mean(doc['max_push_ns'][s][k]):9.1f}"
                       for s in strategies)
        print(f"{t:8.3f} {row}{'  (double support)' if t >= a.t_ss else ''}")
    return doc


def fig5_row(times, fig5_time, tol: float = 1e-6):
    """Index of ``fig5_time`` [s] (the Fig. 5 sweep's push time) among the map's push ``times``
    [s] (within ``tol``), or None where the map does not have it."""
    hits = [k for k, t in enumerate(times) if abs(float(t) - float(fig5_time)) <= tol]
    return hits[0] if hits else None


def write_map(out_dir, cfg, res, times, extra, fig5_slice=None) -> dict:
    """results.json and results.csv of a phase map; returns the JSON document. ``fig5_slice``:
    the index of the Fig. 5 sweep's push time in ``times`` (:func:`fig5_row`), or None."""
    import dataclasses

    os.makedirs(out_dir, exist_ok=True)
    doc = {"config": {**dataclasses.asdict(cfg), **extra}, "push_times_s": [float(t) for t in times],
           "directions_deg": [float(d) for d in res["directions_deg"]],
           "max_push_ns": {s: np.asarray(res[s], float).tolist() for s in cfg.strategies},
           "saturated": {s: np.asarray(res[s + ":saturated"], bool).tolist() for s in cfg.strategies},
           "fig5_slice": fig5_slice}
    with open(os.path.join(out_dir, "results.json"), "w") as f:
        json.dump(doc, f, indent=1)
    with open(os.path.join(out_dir, "results.csv"), "w") as f:
        f.write("push_time_s,direction_deg," + ",".join(cfg.strategies) + "\n")
        for k, t in enumerate(times):
            for j, d in enumerate(doc["directions_deg"]):
                f.write(f"{t:g},{d:g}," + ",".join(f"{doc['max_push_ns'][s][k][j]:g}" for s in cfg.strategies) + "\n")
    return doc


def _edges(x):
    """Cell edges (n+1,) around sorted centres x (n,): the midpoints, extended at both ends."""
    x = np.asarray(x, float)
    if len(x) == 1:
        return np.array([x[0] - 0.05, x[0] + 0.05])
    mid = 0.5 * (x[1:] + x[:-1])
    return np.concatenate([[x[0] - (mid[0] - x[0])], mid, [x[-1] + (x[-1] - mid[-1])]])


def draw_map(out_dir, doc, t_ss, title=""):
    """A heat map (push time x direction) per strategy and the polar slices; the Fig. 5 slice
    (``doc["fig5_slice"]``, where set) outlined in the maps and drawn bold in the slices."""
    from matplotlib.patches import Rectangle

    from dcmjax.plot import _figure

    k5 = doc.get("fig5_slice")
    times, dirs = np.asarray(doc["push_times_s"]), np.asarray(doc["directions_deg"])
    vmax = max(np.max(v) for v in doc["max_push_ns"].values())
    for s, v in doc["max_push_ns"].items():
        fig = _figure((7.0, 4.2))
        ax = fig.add_subplot()
        dd = np.append(dirs, 360.0) - (dirs[1] - dirs[0] if len(dirs) > 1 else 360.0) / 2
        tt = _edges(times)
        im = ax.pcolormesh(dd, tt, np.asarray(v), vmin=0, vmax=vmax, cmap="viridis", shading="flat")
        ax.set_xlim(dd[0], dd[-1])
        ax.set_ylim(tt[0], tt[-1])
        ax.set_yticks(times if len(times) <= 12 else times[::2])
        if tt[0] < t_ss < tt[-1]:  # only where the map reaches the double support (else it widens the axis)
            ax.axhline(t_ss, color="w", ls="--", lw=1)
            ax.text(dd[-1], t_ss, " double support", color="w", va="bottom", ha="right", fontsize=8)
        if k5 is not None:
            ax.add_patch(Rectangle((dd[0], tt[k5]), dd[-1] - dd[0], tt[k5 + 1] - tt[k5], fill=False, ec="w", lw=1.5))
            ax.text(dd[-1], tt[k5 + 1], f"Fig. 5 sweep ({times[k5]:g} s) ", color="w", va="bottom", ha="right",
                    fontsize=8)
        ax.set_xlabel("push direction [deg] (0 forward, 90 left, 180 backward)")
        ax.set_ylabel("push start into the right-stance SS [s]")
        ax.set_xticks(np.arange(0, 360, 45))
        ax.set_title(f"max recoverable push [N s], {s}; {title}", fontsize=10)
        fig.colorbar(im, ax=ax, label="N s")
        fig.tight_layout()
        fig.savefig(os.path.join(out_dir, f"heatmap_{s.replace('+', '_')}.png"), dpi=120)
    fig = _figure((5.6 * len(doc["max_push_ns"]), 5.6))
    th = np.deg2rad(np.append(dirs, dirs[0]))
    for i, (s, v) in enumerate(doc["max_push_ns"].items()):
        ax = fig.add_subplot(1, len(doc["max_push_ns"]), i + 1, projection="polar")
        ax.set_theta_zero_location("N")
        for k, t in enumerate(times):
            c = (0.1 + 0.8 * k / max(1, len(times) - 1), 0.2, 0.9 - 0.8 * k / max(1, len(times) - 1))
            fig5 = k == k5
            ax.plot(th, np.append(v[k], v[k][0]), color="k" if fig5 else c, lw=2.4 if fig5 else 1.2,
                    ls="-" if t < t_ss else ":", label=f"{t:.3f} s" + (" (Fig. 5)" if fig5 else ""), zorder=3 if fig5 else 2)
        ax.set_rmax(vmax * 1.05)
        ax.set_title(f"{s} [N s]", pad=14)
        if i == 0:
            ax.legend(loc="lower left", bbox_to_anchor=(-0.25, -0.2), fontsize=7, ncol=2, frameon=False,
                      title="push start (dotted: DS)", title_fontsize=7)
    fig.suptitle(f"push-phase map slices; {title}", fontsize=10)
    fig.tight_layout()
    fig.savefig(os.path.join(out_dir, "polar_slices.png"), dpi=110)


if __name__ == "__main__":
    main()
    exit_now()  # the runtime's teardown would add 0.9-1.7 s on a GPU (experiments.startup)
