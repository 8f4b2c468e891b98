"""What ends a walking robot's recovery at its measured boundary: per push direction, the
walking MJX rollouts at the largest recovered push ``J`` and at the first failing one
``J + resolution`` of a Fig. 5 results.json, recorded and read for the limits that bind.

    python -m experiments.walk_limits [--robot NAME|FILE] [--boundary RESULTS.json]
        [--strategy ankle+step] [--float64] --out DIR

Each rollout runs the sweep's whole ``settle`` s after the push (its falls are the sweep's);
the rates below are over the window from the push start to the fall (or ``--window`` s after
the push for one that stands):

* ``fall_cause``: the fall criterion nearest its threshold at the last tick before the fall
  (``root`` low, torso ``tilt``; ``contact`` when neither is within 1 cm / 0.05 rad of it: a
  geom off the feet touched the floor, or the state went non-finite);
* ``step_limit``, ``step2_limit``: the limits of :class:`dcmjax.StepLimits` the first and
  the second footstep after the push sit on (within 2 mm, in the frame of the stance footstep
  the generator held: ``x`` the step length, ``y`` the largest lateral step, ``width`` the
  smallest lateral distance), each read when it lands or the robot falls;
  ``step_dx_cm``, ``step_dy_cm`` (and ``step2_``): that footstep minus the planned one;
* ``cop_sat``: the fraction of ticks in which the commanded CoP (the VRP of eq. (10)) lay
  more than 5 mm outside the real support, i.e. the ankle strategy was saturated;
* ``tau_sat``, ``tau_joint``: the fraction of ticks in which some joint torque sat at its
  limit, and the joint that did so most often;
* ``tilt_max_deg``, ``root_min_m``: the largest torso tilt and the lowest root height.

Writes ``DIR/limits.json`` (the settings, one record per rollout and a count of each cause
over the failing pushes) and ``DIR/limits.csv``, and prints the table. It reads the sweep's
``config`` (gait, push setting, K_xi, ``replan``, tuned ``params``; the virtual foot is the robot's or the tuned one) so that the rollouts
are the sweep's own; ``agrees`` says whether each outcome matches it.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

from experiments.robot_args import add_robot_args, load

STEP_TOL = 2e-3  # [m] a footstep this close to a limit sits on it
COP_TOL = 5e-3  # [m] commanded CoP this far outside the support: the ankle is saturated
TAU_TOL = 1e-3  # relative: a torque this close to its limit sits on it


def step_limits_hit(step_xy, stance, limits, side_reference_xy) -> list:
    """The limits of :func:`dcmjax.push.limit_footstep` a footstep ``step_xy`` (2,) [m]
    sits on (within ``STEP_TOL``), around ``stance`` (3,: x, y, yaw); ``limits``: (max_dx,
    max_dy, min_width, nominal_width) [m]; ``side_reference_xy`` (2,): the planned
    footstep, whose side of the stance foot the step keeps. ``x``: the step length, ``y``:
    the largest lateral step, ``width``: the smallest lateral distance."""
    from dcmjax.push import StepLimits, lateral_range

    max_dx = float(limits[0])
    lat_lo, lat_hi = (float(v) for v in lateral_range(StepLimits(*(float(v) for v in limits))))
    c, s = np.cos(stance[2]), np.sin(stance[2])
    to_stance = lambda p: (np.asarray(p, float) - np.asarray(stance[:2], float)) @ np.array([[c, -s], [s, c]])
    side = 1.0 if to_stance(side_reference_xy)[1] >= 0 else -1.0
    dx, lateral = to_stance(step_xy) * np.array([1.0, side])
    hit = []
    if abs(dx) >= max_dx - STEP_TOL:
        hit.append("x")
    if lateral >= lat_hi - STEP_TOL:
        hit.append("y")
    if lateral <= lat_lo + STEP_TOL:
        hit.append("width")
    return hit


def fall_cause(root_z: float, tilt: float, root_min: float, tilt_max: float) -> str:
    """The criterion nearest its threshold at the last tick before a fall (see the module)."""
    if root_z - root_min < 0.01:
        return "root"
    if tilt_max - tilt < 0.05:
        return "tilt"
    return "contact"


def analyse(tr, res, k: int, t_push: float, window: float, push_step: int, feet_plan, limits, tau_lo, tau_hi,
            joint_names, root_min: float, tilt_max: float, dt: float) -> dict:
    """One rollout ``k`` of a batched NumPy trace ``tr`` / result ``res`` (see the module)."""
    t = tr.t[k]
    fell = bool(res.fallen[k])
    t_end = float(res.t_fall[k]) if fell else t_push + window
    win = (t >= t_push) & (t < t_end) & ~tr.fallen[k]
    last = max(int(np.searchsorted(t, t_end)) - 1, 0)
    rec = {"fallen": fell, "t_fall_s": round(float(res.t_fall[k]) - t_push, 3) if fell else None}
    rec["fall_cause"] = (fall_cause(float(tr.pelvis[k, last, 2]), float(tr.pelvis_tilt[k, last]), root_min, tilt_max)
                         if fell else None)
    # the first two footsteps after the push, each as adjusted up to its touchdown (or the
    # fall), against the stance footstep the generator held then
    for key, i_step in (("step", push_step + 1), ("step2", push_step + 2)):
        t_td = phase_end(tr, k, i_step - 1)
        j = min(int(np.searchsorted(t, t_td)), last) if t_td is not None else last
        fs = tr.footsteps[k, j]
        rec[f"{key}_limit"] = step_limits_hit(fs[i_step, :2], fs[i_step - 1], limits, feet_plan[i_step, :2])
        d = fs[i_step, :2] - feet_plan[i_step, :2]
        rec[f"{key}_dx_cm"], rec[f"{key}_dy_cm"] = round(100 * float(d[0]), 1), round(100 * float(d[1]), 1)
    outside = np.linalg.norm(tr.vrp_cmd[k][:, :2] - tr.cop[k][:, :2], axis=1) > COP_TOL
    rec["cop_sat"] = round(float(outside[win].mean()) if win.any() else 0.0, 3)
    tau = tr.tau[k]
    at_lim = (tau >= tau_hi - TAU_TOL * np.abs(tau_hi)) | (tau <= tau_lo + TAU_TOL * np.abs(tau_lo))
    at_lim = at_lim[win] if win.any() else at_lim[:0]
    rec["tau_sat"] = round(float(at_lim.any(axis=1).mean()) if len(at_lim) else 0.0, 3)
    counts = at_lim.sum(axis=0) if len(at_lim) else np.zeros(len(joint_names))
    rec["tau_joint"] = joint_names[int(np.argmax(counts))] if counts.max() > 0 else None
    rec["tilt_max_deg"] = round(float(np.degrees(tr.pelvis_tilt[k][win].max())) if win.any() else 0.0, 1)
    rec["root_min_m"] = round(float(tr.pelvis[k][win, 2].min()) if win.any() else 0.0, 3)
    return rec


def phase_end(tr, k: int, step: int):
    """The time [s] the single support of ``step`` ends (its swing foot's touchdown) in
    rollout ``k``: the first tick whose phase step is past ``step``; None if never."""
    later = np.nonzero(tr.step[k] > step)[0]
    return float(tr.t[k, later[0]]) if len(later) else None


def read_boundary(path: str, strategy: str):
    """``(config, directions_deg (D,), max_push_ns (D,))`` of a walking MJX Fig. 5
    results.json; SystemExit naming ``boundary`` where it is anything else."""
    try:
        doc = json.load(open(path))
        cfg, dirs = doc["config"], np.asarray(doc["directions_deg"], float)
        J = np.asarray(doc["max_push_ns"][strategy], float)
        float(cfg["resolution"])
    except (OSError, KeyError, ValueError, TypeError) as e:
        raise SystemExit(f"boundary: cannot read {path} ({e!r})") from None
    if cfg.get("backend") != "mjx" or cfg.get("mjx_standing") or cfg.get("stumble") is not None:
        raise SystemExit(f"boundary: {path} is not a walking MJX sweep (backend mjx, no --mjx-standing, no stumble)")
    if J.shape != dirs.shape:
        raise SystemExit(f"boundary: {path} has {len(dirs)} directions but {J.size} {strategy} values")
    return cfg, dirs, J


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    add_robot_args(ap)
    ap.add_argument("--boundary", default=None,
                    help="a walking Fig. 5 results.json (default: the robot's docs/fig5_mjx_walk_<robot>_full)")
    ap.add_argument("--strategy", default="ankle+step", choices=("ankle", "ankle+step"))
    ap.add_argument("--window", type=float, default=1.0, help="[s] after the push, for a rollout that stands")
    ap.add_argument("--float64", action="store_true",
                    help="run in float64 (default float32, as fig5_polar_sweep runs: the sweep's own outcomes)")
    ap.add_argument("--out", required=True)
    a = ap.parse_args(argv)
    if not a.window > 0:
        raise SystemExit(f"window: must be > 0, got {a.window}")
    if a.boundary:  # before anything is set up
        cfg, dirs, J = read_boundary(a.boundary, a.strategy)
    import jax

    jax.config.update("jax_enable_x64", a.float64)
    import jax.numpy as jnp

    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.sim.common import Push
    from experiments.tune_mjx_walk import default_boundary

    h = load(a)
    path = a.boundary or default_boundary(h.name)
    if not a.boundary:
        cfg, dirs, J = read_boundary(path, a.strategy)
    res_ns = float(cfg["resolution"])
    kw = {} if cfg.get("k_xi") is None else {"k_xi": cfg["k_xi"]}
    d0, feet, params = W.walk_setup(h, 10, cfg.get("step_length"), cfg.get("t_ss"), cfg.get("t_ds"), **kw)
    if cfg.get("params"):  # the sweep's tuned parameters, applied as fig5_polar_sweep does
        from dcmjax.tune_walk import apply_params, load_params_for

        params = apply_params(params, load_params_for(cfg["params"], h, field="boundary's params"))
    gen = params.gen._replace(stepping=1.0 if a.strategy == "ankle+step" else 0.0)
    params = params._replace(gen=gen if cfg.get("replan") is None else gen._replace(replan=float(cfg["replan"])))
    gait = params.gen.gait
    dt = float(h.mj.opt.timestep)
    push_step, settle = int(cfg["push_step"]), float(cfg["settle"])
    t_push = gait.single_support_start(push_step) + float(cfg["push_time"])
    n_ticks = int(round((t_push + settle) / dt))  # the sweep's whole run: its falls are these falls
    impulses = np.concatenate([J, J + res_ns])
    angles = np.deg2rad(np.concatenate([dirs, dirs]))
    dtype = d0.qpos.dtype

    def one(direction, impulse):
        push = Push(direction, impulse, jnp.asarray(t_push, dtype), jnp.asarray(cfg["push_duration"], dtype))
        return W.rollout(h, params._replace(push=push), jnp.asarray(feet, dtype), n_ticks, d0, record=True)

    t0 = time.perf_counter()
    res, tr = jax.jit(jax.vmap(one))(jnp.asarray(angles, dtype), jnp.asarray(impulses, dtype))
    res, tr = (jax.tree_util.tree_map(np.asarray, x) for x in (res, tr))
    wall = time.perf_counter() - t0
    import mujoco

    names = [mujoco.mj_id2name(h.mj, mujoco.mjtObj.mjOBJ_ACTUATOR, i) or f"a{i}" for i in range(h.mj.nu)]
    limits = cfg.get("step_limits") or [h.defaults[k] for k in ("max_step_x", "max_step_y", "min_step_width",
                                                                   "nominal_width")]
    records = []
    for k in range(len(impulses)):
        rec = {"direction_deg": float(dirs[k % len(dirs)]), "impulse_ns": float(impulses[k]),
               "expected": "recovered" if k < len(dirs) else "falls"}
        rec.update(analyse(tr, res, k, t_push, a.window, push_step, np.asarray(feet), limits,
                           np.asarray(h.ctrl_lo), np.asarray(h.ctrl_hi), names, float(params.pelvis_min),
                           float(params.tilt_max), dt))
        rec["agrees"] = rec["fallen"] == (k >= len(dirs))
        records.append(rec)
    fails = [r for r in records if r["expected"] == "falls"]
    summary = {"fall_cause": _count(r["fall_cause"] or "stands" for r in fails),
               "step_limit": _count("+".join(r["step_limit"]) or "none" for r in fails),
               "step2_limit": _count("+".join(r["step2_limit"]) or "none" for r in fails),
               "cop_sat_mean": round(float(np.mean([r["cop_sat"] for r in fails])), 3),
               "tau_sat_mean": round(float(np.mean([r["tau_sat"] for r in fails])), 3),
               "tau_joint": _count(r["tau_joint"] or "none" for r in fails),
               "agree": sum(r["agrees"] for r in records), "rollouts": len(records)}
    os.makedirs(a.out, exist_ok=True)
    out = {"robot": h.name, "boundary": os.path.relpath(path), "strategy": a.strategy, "resolution_ns": res_ns,
           "window_s": a.window, "float64": a.float64, "wall_s": round(wall, 1), "summary": summary,
           "rollouts": records}
    json.dump(out, open(os.path.join(a.out, "limits.json"), "w"), indent=1)
    keys = ["direction_deg", "impulse_ns", "expected", "fallen", "agrees", "t_fall_s", "fall_cause", "step_limit",
            "step_dx_cm", "step_dy_cm", "step2_limit", "step2_dx_cm", "step2_dy_cm", "cop_sat", "tau_sat", "tau_joint", "tilt_max_deg", "root_min_m"]
    with open(os.path.join(a.out, "limits.csv"), "w") as f:
        f.write(",".join(keys) + "\n")
        for r in records:
            f.write(",".join("+".join(r[k]) if isinstance(r[k], list) else str(r[k]) for k in keys) + "\n")
    print(f"{h.name}: {len(records)} rollouts in {wall:.0f} s (incl. compilation); boundary {out['boundary']}")
    print(" dir    J  | at J: cop_sat tau_sat        | at J+{:.0f}: fall cause    t_fall step  d[cm]       "
          "step2 d[cm]       cop_sat tau_sat joint              tilt".format(res_ns))
    n = len(dirs)
    for i in range(n):
        r0, r1 = records[i], records[n + i]
        print(f"{r0['direction_deg']:4.0f} {r0['impulse_ns']:5.1f} |  {r0['cop_sat']:5.2f}  {r0['tau_sat']:5.2f}  "
              f"{'' if r0['agrees'] else '(fell!)':7s}| {'yes' if r1['fallen'] else 'NO ':4s} "
              f"{str(r1['fall_cause']):8s} {r1['t_fall_s'] if r1['t_fall_s'] is not None else '-':>6} "
              f"{'+'.join(r1['step_limit']) or '-':7s} {r1['step_dx_cm']:5.1f} {r1['step_dy_cm']:5.1f}  "
              f"{'+'.join(r1['step2_limit']) or '-':7s} {r1['step2_dx_cm']:5.1f} {r1['step2_dy_cm']:5.1f}  "
              f"{r1['cop_sat']:5.2f}  {r1['tau_sat']:5.2f} {str(r1['tau_joint']):18s} {r1['tilt_max_deg']:5.1f}")
    print("failing pushes:", json.dumps(summary))


def _count(items) -> dict:
    out: dict = {}
    for x in items:
        out[x] = out.get(x, 0) + 1
    return dict(sorted(out.items(), key=lambda kv: -kv[1]))


if __name__ == "__main__":
    main()
