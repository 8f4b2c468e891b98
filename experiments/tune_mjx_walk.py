"""``python -m experiments.tune --backend mjx-walk --robot NAME --steps N --out DIR``: tune the
virtual foot, K_xi and three whole-body gains through the walking MJX humanoid
(:mod:`dcmjax.tune_walk`), then measure what it bought with the MJX Fig. 5 sweep.

Writes DIR/result.json: ``params`` (loadable by ``fig5_polar_sweep --params``, both
backends), ``log`` (loss per step), ``gradient_check`` (jvp vs central differences along a
random direction, float64 only), ``validation`` (``directions_deg``, ``before`` and
``after`` = ``{"ankle+step": [N s per direction]}`` from the walking MJX sweep,
``area_before``, ``area_after`` = pi mean(J^2)), and the configuration and timing.
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np


def default_boundary(robot_name: str) -> str:
    """The committed strict walking Fig. 5 reading of a robot (``--refine full``: the last
    1 N s level below the first failure), its measured boundary; committed for toro and the
    G1 (docs/fig5_mjx_walk_<robot>_full; toro's repeated exactly on 2026-12-17). Other robots pass
    ``--boundary``."""
    docs = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "docs")
    return os.path.join(docs, f"fig5_mjx_walk_{robot_name}_full", "results.json")


def sweep_argv(a, params_file: str | None, out: str, directions: int, setting=()) -> list:
    """The walking MJX sweep's options for a validation, ankle + stepping, with or without
    tuned parameters; ``setting``: extra options (e.g. another gait)."""
    argv = ["--backend", "mjx", "--robot", a.robot, "--directions", str(directions), "--strategies", "ankle+step",
            "--out", out, "--no-progress", *setting] + (["--mjcf", a.mjcf] if a.mjcf else [])
    if params_file:
        argv += ["--params", params_file]
    if a.validate_refine:
        argv += ["--refine", a.validate_refine]
    if a.deterministic:
        argv += ["--deterministic"]
    if a.replan is not None:  # before and after on the same walk: the sweep measures the tuning alone
        argv += ["--replan", str(a.replan)]
    return argv


def validation_sweep(a, params_file: str | None, out: str, directions: int, setting=()) -> dict:
    """The walking MJX Fig. 5 sweep of :func:`sweep_argv`. Resumes from ``out`` (the sweep's
    cells.jsonl)."""
    from experiments import fig5_polar_sweep

    doc = fig5_polar_sweep.main(sweep_argv(a, params_file, out, directions, setting))
    return {"directions_deg": doc["directions_deg"], "ankle+step": doc["max_push_ns"]["ankle+step"]}


def ensemble_times(push_time: float, k, dt, t_ss: float) -> list:
    """``k`` push start times [s], ``dt`` apart, centred on ``push_time``: the ensemble a
    validation reads each direction over (ValueError naming ``validate_ensemble`` unless
    k >= 2, dt > 0 and every time lies in the single support [0, t_ss))."""
    from dcmjax.tune_walk import check_push_times, jitter_offsets

    times = push_time + np.asarray(jitter_offsets(k, dt, "validate_ensemble"))
    check_push_times(times, t_ss, "validate_ensemble")
    return [round(float(t), 6) for t in times]


def ensemble_sweep(a, params_file: str | None, out: str, directions: int, times, setting=()) -> dict:
    """The validation sweep at each of the push start ``times`` [s], as one push-phase map
    (every time in the same batched passes). Returns ``{"directions_deg", "ankle+step":
    [[N s per direction] per time]}``."""
    from experiments import push_phase_map

    push = ["--push-times", ",".join(f"{t:g}" for t in times)]
    doc = push_phase_map.main(sweep_argv(a, params_file, out, directions, [*setting, *push]))
    return {"directions_deg": doc["directions_deg"], "ankle+step": doc["max_push_ns"]["ankle+step"]}


def compare_ensemble(before: dict, after: dict, times, **extra) -> dict:
    """:func:`compare` of the per-direction medians over the push times (``before`` /
    ``after`` from :func:`ensemble_sweep`), plus every time's values and its area ratio."""
    med = lambda m: {"directions_deg": m["directions_deg"], "ankle+step": np.median(np.asarray(m["ankle+step"], float), 0).tolist()}
    per_time = [area(x) / max(area(y), 1e-9) for x, y in zip(after["ankle+step"], before["ankle+step"])]
    return {**compare(med(before), med(after), **extra), "reading": "median over the push times, per direction",
            "push_times_s": list(times), "per_time": {"before": before["ankle+step"], "after": after["ankle+step"],
                                                      "area_ratio": per_time}}


def compare(before: dict, after: dict, **extra) -> dict:
    """The before/after record of results.json: values per direction, areas pi mean(J^2)."""
    worst = float(np.min(np.subtract(after["ankle+step"], before["ankle+step"])))
    return {**extra, "directions_deg": before["directions_deg"], "before": {"ankle+step": before["ankle+step"]},
            "after": {"ankle+step": after["ankle+step"]}, "area_before": area(before["ankle+step"]),
            "area_after": area(after["ankle+step"]), "area_ratio": area(after["ankle+step"]) / max(area(before["ankle+step"]), 1e-9),
            "worst_change_ns": worst}


def area(values) -> float:
    v = np.asarray(values, float)
    return float(np.pi * np.mean(v**2))


def run_validations(a, robot, doc: dict, path: str) -> None:
    """The MJX sweeps that judge the tuning, each written into ``doc`` (and ``path``) as it
    ends: ``validation`` (the Fig. 5 setting), ``heldout`` (another gait and push time, not
    in the objective), ``lip_transfer`` (the LIP tuner's parameters on the same sweep) and,
    with ``--validate-ensemble``, ``validation_ensemble`` / ``heldout_ensemble`` (each
    direction's median over push start times around the setting's: one strict reading moves
    single directions by several N s under sub-millimetre parameter changes)."""
    from dcmjax.plot import polar_plot

    n = a.validate_directions
    sub = lambda name: os.path.join(a.out, name)

    def save():
        with open(path, "w") as f:
            json.dump(doc, f, indent=1)

    before = validation_sweep(a, None, sub("sweep_before"), n)
    after = validation_sweep(a, path, sub("sweep_after"), n)
    doc["validation"] = v = compare(before, after, refine=a.validate_refine)
    save()
    print(f"validation ({n} directions): area {v['area_before']:.0f} -> {v['area_after']:.0f} "
          f"(x{v['area_ratio']:.3f}); worst direction {v['worst_change_ns']:+.0f} N s")
    polar_plot(sub("polar_before_after.png"), np.asarray(before["directions_deg"]),
               {"ankle+step, before": np.asarray(before["ankle+step"]),
                "ankle+step, tuned": np.asarray(after["ankle+step"])},
               title=f"MJX walking {robot.name}: before / after tuning [N s]")
    if not a.no_heldout:
        t_ss, t_ds, t_push = a.heldout
        setting = ["--t-ss", f"{t_ss:g}", "--t-ds", f"{t_ds:g}", "--push-time", f"{t_push:g}"]
        hb = validation_sweep(a, None, sub("heldout_before"), n, setting)
        ha = validation_sweep(a, path, sub("heldout_after"), n, setting)
        doc["heldout"] = h = compare(hb, ha, t_ss=t_ss, t_ds=t_ds, push_time=t_push)
        save()
        print(f"held out (T_SS/T_DS {t_ss:g}/{t_ds:g} s, push {t_push:g} s into the single support): area "
              f"{h['area_before']:.0f} -> {h['area_after']:.0f} (x{h['area_ratio']:.3f}); worst {h['worst_change_ns']:+.0f} N s")
    if a.lip_params:
        lt = validation_sweep(a, a.lip_params, sub("sweep_lip_params"), n)
        doc["lip_transfer"] = t = compare(before, lt, params=json.load(open(a.lip_params))["params"],
                                          params_file=a.lip_params)
        save()
        print(f"LIP-tuned parameters on the MJX sweep: area {t['area_before']:.0f} -> {t['area_after']:.0f} "
              f"(x{t['area_ratio']:.3f}); worst {t['worst_change_ns']:+.0f} N s")
    for key, label, setting in ensemble_settings(a):
        times = a.ensemble_times[key]
        eb = ensemble_sweep(a, None, sub(f"{key}_ensemble_before"), n, times, setting)
        ea = ensemble_sweep(a, path, sub(f"{key}_ensemble_after"), n, times, setting)
        doc[f"{key}_ensemble"] = e = compare_ensemble(eb, ea, times, refine=a.validate_refine)
        save()
        print(f"{label}, median over push times {times} s: area {e['area_before']:.0f} -> {e['area_after']:.0f} "
              f"(x{e['area_ratio']:.3f}; per time x{min(e['per_time']['area_ratio']):.3f} to "
              f"x{max(e['per_time']['area_ratio']):.3f}); worst direction {e['worst_change_ns']:+.1f} N s")


def ensemble_settings(a) -> list:
    """``(key, label, sweep options)`` of the ensemble validations ``--validate-ensemble``
    asks for: the Fig. 5 setting and, unless ``--no-heldout``, the held-out gait."""
    if not getattr(a, "ensemble_times", None):
        return []
    out = [("validation", "Fig. 5 setting", [])]
    if not a.no_heldout:
        out.append(("heldout", "held out", ["--t-ss", f"{a.heldout[0]:g}", "--t-ds", f"{a.heldout[1]:g}"]))
    return out


def gradient_label(a, n_leaves: int = 6) -> str:
    if a.gradient == "smoothed":
        return (f"antithetic estimate of the Gaussian-smoothed loss's gradient (dcmjax.smoothed_grad), sigma "
                f"{a.sigma:g}, {a.samples} pairs ({2 * a.samples + 1} evaluations per step)")
    return f"forward mode (jax.jacfwd), {n_leaves} tangents"


def aux_objectives(a, TW, robot, cfg, dirs) -> list:
    """The objectives of the ``--aux-setting`` walks (ValueError naming the option)."""
    settings, files = a.aux_setting or [], a.aux_boundary or []
    if len(settings) != len(files):
        raise ValueError(f"aux_boundary: one walking Fig. 5 results.json per --aux-setting, got {len(files)} for "
                         f"{len(settings)}")
    out = []
    for (t_ss, t_ds, t_push), path in zip(settings, files):
        if not (np.isfinite([t_ss, t_ds, t_push]).all() and t_ss > 0 and t_ds > 0 and 0 <= t_push < t_ss):
            raise ValueError(f"aux_setting: T_SS > 0, T_DS > 0 and 0 <= PUSH_TIME < T_SS, got {t_ss:g} {t_ds:g} {t_push:g}")
        if not a.no_heldout and np.allclose([t_ss, t_ds, t_push], a.heldout):
            raise ValueError(f"aux_setting: {t_ss:g} {t_ds:g} {t_push:g} is the held-out setting (--heldout); "
                             f"in the objective it would not be held out")
        if not os.path.isfile(path):
            raise ValueError(f"aux_boundary: no file {path}")
        c = cfg._replace(t_ss=float(t_ss), t_ds=float(t_ds), push_time=float(t_push))
        out.append(TW.make_objective(robot, TW.boundary_of(path, dirs), c))
    return out


def main_mjx_walk(a):
    if a.deterministic:  # before the backend starts
        from experiments.startup import use_deterministic_ops

        use_deterministic_ops()
    import jax

    if not a.float32:
        jax.config.update("jax_enable_x64", True)
    from dcmjax import tune_walk as TW
    from dcmjax.optim import check_backtracks
    from experiments.robot_args import load

    t0 = time.perf_counter()
    smoothed = a.gradient == "smoothed"
    try:
        if smoothed:  # before the robot is loaded
            from dcmjax.smoothed_grad import check_settings

            check_settings(a.sigma, a.samples)
        if a.ladder is not None:
            TW.check_ladder(a.ladder)
            if not smoothed:
                raise ValueError("ladder: the ladder objective is piecewise constant in the parameters; "
                                 "use --gradient smoothed")
        if a.w_worst is not None:
            if a.ladder is None:
                raise ValueError("w_worst: weighs the ladder objective's shortfall; pass --ladder too")
            TW.check_w_worst(a.w_worst)
        guard_levels = 1 if a.guard_levels is None else a.guard_levels
        if a.max_drop is not None:
            if a.ladder is None:
                raise ValueError("max_drop: guards the ladder objective's directions; pass --ladder too")
            TW.check_max_drop(a.max_drop, guard_levels)
        elif a.guard_levels is not None:
            raise ValueError("guard_levels: the guard's floor pushes per direction; pass --max-drop too")
        if a.backtracks is not None:
            if a.max_drop is None:
                raise ValueError("backtracks: takes back steps that break the max_drop guard; pass --max-drop too")
            check_backtracks(a.backtracks)
        if a.finish and not os.path.isfile(os.path.join(a.out, "checkpoint.json")):
            raise ValueError(f"finish: no checkpoint.json in {a.out} to finish from")
        if a.validate_ensemble is not None:  # K and DT before the robot loads; the times' range below
            TW.jitter_offsets(*a.validate_ensemble, "validate_ensemble")
        if a.push_jitter is not None:
            TW.jitter_offsets(*a.push_jitter)
        # the optional leaves asked for (--tune-replan, --tune-step-vel-mix, --tune-foot-shift): name -> start
        optional = {name: getattr(a, leaf.field) for name, leaf in TW.OPTIONAL_LEAVES.items()
                    if getattr(a, leaf.field) is not None}
        for name, start in optional.items():  # before the robot loads
            TW.OPTIONAL_LEAVES[name].check(start)
        if a.tune_replan is not None and a.replan is not None:
            raise ValueError("tune_replan: tunes the re-planning share; --replan fixes it (pass one of them)")
        if a.freeze:
            TW.check_freeze(a.freeze, TW.NAMES + tuple(optional))
        robot = load(a)
        cfg = TW.SMALL_CONFIG if a.small else TW.WalkTuneConfig()
        if a.directions is not None:
            cfg = cfg._replace(directions=a.directions)
        if a.horizon is not None:
            cfg = cfg._replace(horizon=a.horizon)
        if a.w_dev is not None:
            cfg = cfg._replace(w_dev=a.w_dev)
        if a.replan is not None:
            from dcmjax.push import check_replan

            check_replan("replan", a.replan)
            cfg = cfg._replace(replan=float(a.replan))
        if a.ladder is not None:
            cfg = cfg._replace(ladder=tuple(a.ladder))
        if a.w_worst is not None:
            cfg = cfg._replace(w_worst=float(a.w_worst))
        if a.push_jitter is not None:
            cfg = cfg._replace(push_jitter=TW.jitter_offsets(*a.push_jitter))
        if a.max_drop is not None:
            cfg = cfg._replace(max_drop=float(a.max_drop), guard_levels=guard_levels)
        boundary_file = a.boundary or default_boundary(robot.name)
        if not os.path.isfile(boundary_file):
            raise ValueError(f"boundary: no measured walking Fig. 5 results at {boundary_file} (run "
                             f"fig5_polar_sweep --backend mjx --robot {a.robot} first, or pass --boundary)")
        if a.lip_params:  # checked now, not after the tuning: it must fit this robot's sole
            TW.load_params_for(a.lip_params, robot, "lip_params")
        theta0 = TW.from_params(robot)
        if a.init_params:
            init = TW.load_params_for(a.init_params, robot, "init_params")  # names the option itself
            try:
                theta0 = TW.from_params(robot, **init)
            except ValueError as e:
                raise ValueError(f"init_params: {e}") from None
        for name, start in optional.items():
            theta0 = TW.OPTIONAL_LEAVES[name].add(theta0, robot, start)
        for name, leaf in TW.OPTIONAL_LEAVES.items():
            if leaf.must_tune and name not in optional and a.init_params and leaf.param in init:
                option = "--" + leaf.field.replace("_", "-")
                raise ValueError(f"init_params: {a.init_params} carries a tuned {leaf.param}; pass {option} "
                                 f"{init[leaf.param]:.6g} to go on tuning it (without, it would be dropped)")
        if a.validate_ensemble is not None:  # checked now, not after the tuning
            k, dt = a.validate_ensemble
            # the validation sweeps run the robot's own gait, pushed cfg.push_time into its single support
            a.ensemble_times = {"validation": ensemble_times(cfg.push_time, k, dt, float(robot.defaults["t_ss"]))}
            if not a.no_heldout:
                a.ensemble_times["heldout"] = ensemble_times(a.heldout[2], k, dt, a.heldout[0])
        dirs = np.arange(cfg.directions) * 360.0 / cfg.directions
        boundary = TW.boundary_of(boundary_file, dirs)
        obj = TW.make_objective(robot, boundary, cfg)
        aux = aux_objectives(a, TW, robot, cfg, dirs)
        obj = TW.combine_objectives([obj, *aux])
        theta_all = theta0
        if a.freeze:
            obj, theta0 = TW.freeze(obj, theta0, a.freeze)
        if smoothed:
            from dcmjax.smoothed_grad import smoothed_value_and_grad

            vg = smoothed_value_and_grad(obj.value, tuple(theta0), obj.dtype, a.sigma, a.samples)
        else:
            vg = TW.value_and_jacfwd(obj)
    except ValueError as e:
        sys.exit(f"error: {e}")
    steps = 2 if a.small else a.steps
    print(f"mjx-walk ({robot.name}): {len(obj.pushes['impulse_ns'])} pushes (boundary {np.round(boundary, 1).tolist()} "
          f"N s x {list(cfg.ladder or cfg.factors)}{' (ladder)' if cfg.ladder else ''}, small x {cfg.small_factor}), horizon {cfg.horizon} s after the push, {steps} "
          f"steps, lr {a.lr}, {obj.dtype}, gradients: {gradient_label(a, len(theta0))}"
          + "".join(f"; with the walk T_SS/T_DS {t[0]:g}/{t[1]:g} s pushed {t[2]:g} s into its single support "
                    f"(boundary {f})" for t, f in zip(a.aux_setting or [], a.aux_boundary or [])))
    objective = cfg._asdict()
    if not cfg.replan:  # the paper's walk: the key of the runs made before the option existed
        objective.pop("replan")
    for k in ("t_ss", "t_ds"):  # likewise: the robot's gait
        if objective.get(k) is None:
            objective.pop(k, None)
    if not cfg.push_jitter:  # likewise: one push time
        objective.pop("push_jitter")
    if cfg.max_drop is None:  # likewise: no guard
        objective.pop("max_drop")
        objective.pop("guard_levels")
    config = {"backend": "mjx-walk", "robot": robot.describe(), "steps": steps, "lr": a.lr, "dtype": str(obj.dtype),
              "objective": objective, "pushes": obj.pushes, "boundary_file": boundary_file,
              "gradient": gradient_label(a, len(theta0)), "init_params": a.init_params,
              **{f"{TW.OPTIONAL_LEAVES[name].field}_start": start for name, start in optional.items()},
              **({"deterministic": True} if a.deterministic else {}),
              **({"freeze": list(a.freeze)} if a.freeze else {}),
              **({"backtracks": a.backtracks} if a.backtracks is not None else {}),
              **({"aux_settings": [{"t_ss": t[0], "t_ds": t[1], "push_time": t[2], "boundary_file": f}
                                   for t, f in zip(a.aux_setting, a.aux_boundary)]} if a.aux_setting else {})}
    if not a.float32 and not smoothed:  # the check of the jvp the tuner uses
        rng = np.random.default_rng(0)
        direction = {k: float(v) for k, v in zip(theta0, rng.normal(size=len(theta0)))}
        t = time.perf_counter()
        chk = TW.directional_check(obj, theta0, direction, h=1e-4)
        config["gradient_check"] = {**chk, "direction": direction, "wall_s": time.perf_counter() - t}
        print(f"gradient check (random direction, float64): jvp {chk['jvp']:.8g} fd {chk['fd']:.8g} "
              f"rel_err {chk['rel_err']:.2e}; on the {chk['n_smooth']} of {chk['n_pushes']} pushes whose fall "
              f"outcome is the same at theta +- h: rel_err {chk['smooth']['rel_err']:.2e} (worst push "
              f"{chk['per_push_max_rel_err'] if chk['per_push_max_rel_err'] is None else format(chk['per_push_max_rel_err'], '.2e')})")
    os.makedirs(a.out, exist_ok=True)
    ckpt_path = os.path.join(a.out, "checkpoint.json")
    key = json.loads(json.dumps({k: config[k] for k in ("robot", "lr", "dtype", "objective", "pushes", "gradient", "init_params",
                                                         *(f"{leaf.field}_start" for leaf in TW.OPTIONAL_LEAVES.values()),
                                                         "aux_settings", "deterministic", "freeze", "backtracks")
                              if k in config}))
    resume = None
    if os.path.isfile(ckpt_path):
        ck = json.load(open(ckpt_path))
        if ck.get("key") == key:
            resume = ck
            print(f"resuming from {ckpt_path} after step {len(ck['log'])}")
        else:
            print(f"{ckpt_path}: another configuration, starting afresh")

    def checkpoint(doc):  # written after every step: a killed run resumes from here
        tmp = ckpt_path + ".tmp"
        with open(tmp, "w") as f:
            json.dump({"key": key, **doc}, f)
        os.replace(tmp, ckpt_path)

    t_tune = time.perf_counter()
    if a.finish:  # a killed run: its logged steps as they are, none evaluated again
        if resume is None:
            sys.exit(f"error: finish: {ckpt_path} was written by another configuration (pass the killed run's options)")
        log = list(resume["log"])
        k, theta = TW.best_logged(obj, log)
        config["finished_from_checkpoint"] = {"logged_steps": len(log), "chosen_step": k,
                                              "steps_wall_s": sum(e["wall_s"] for e in log)}
        print(f"finish: {len(log)} logged steps in {ckpt_path}, step {k} chosen")
    else:
        theta, log = TW.tune(obj, theta0, steps=steps, lr=a.lr, progress=not a.no_progress, vg=vg,
                             checkpoint=checkpoint, resume=resume, backtracks=a.backtracks)
    config["tune_wall_s"] = time.perf_counter() - t_tune
    config["resumed_after_step"] = None if resume is None else len(resume["log"])
    if a.backtracks is not None:  # the loop stops early after backtracks + 1 rejections in a row
        config["backtracking"] = {"stopped_early": len(log) <= steps,
                                  "taken_back": [i for i, e in enumerate(log) if not e.get("accepted", True)]}
    walk = {"replan": cfg.replan} if cfg.replan else {}  # the walk the parameters were tuned on
    params = {**TW.export_params(theta, robot), **walk}
    path = os.path.join(a.out, "result.json")
    doc = {"params": params, "params_before": {**TW.export_params(theta_all, robot), **walk}, "log": log, "config": config}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    if TW.guarded(cfg):  # the step tune() returned: the best where every floor push stands
        k, _ = TW.best_logged(obj, log)
        print(f"guard (a push {cfg.max_drop:g} N s below each direction's boundary must stand): step {k} chosen, loss "
              f"{log[k]['loss']:.4f}, {log[k]['floor_falls']:g} floor falls; steps without one: "
              f"{[i for i, e in enumerate(log) if e['floor_falls'] == 0]}"
              + (f"; steps taken back: {config['backtracking']['taken_back']}"
                 + (f"; stopped after {a.backtracks} halvings in a row" if config["backtracking"]["stopped_early"] else "")
                 if a.backtracks is not None else ""))
    print(f"loss {log[0]['loss']:.4f} -> {min(e['loss'] for e in log):.4f}; params "
          f"{ {k: round(v, 4) for k, v in params.items()} }; tuning {config['tune_wall_s']:.1f} s")
    if a.validate_directions > 0:
        run_validations(a, robot, doc, path)
    config["wall_s"] = time.perf_counter() - t0
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    print(f"wall time {config['wall_s']:.1f} s; wrote {path}")
    return doc
