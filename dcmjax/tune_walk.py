"""Gradient tuning through the **walking** MJX humanoid (issue 11): the virtual foot, K_xi and
three whole-body controller gains, for any :class:`dcmjax.robots.Robot`.

Parameters: :mod:`dcmjax.walk_params` (the unconstrained ``theta`` leaves and their
constraints; re-exported here).

Objective (:func:`make_objective`): walking rollouts in the Fig. 5 setting (the push 0.05 s
into the right-stance single support of step 3, 0.1 s long), ``horizon`` s past the push:

* **boundary pushes**: ``directions`` directions x ``factors`` (default 0.85, 1.1) of the
  robot's *measured* maximum recoverable push with stepping (a Fig. 5 results.json of the
  walking robot, interpolated over directions): where a parameter change decides between
  recovery and a fall;
* **small pushes**: the same directions at ``small_factor`` (0.3) of that boundary: the
  footsteps should not move (the ankle set of the virtual foot absorbs them).

    loss = mean_boundary log(1 + ebar / err_scale) + w_dev * mean_small D / dev_scale

ebar: the RMS over the whole run of the DCM error |xi - xi_ref| (xy) before a fall, with
every tick after a fall counted as ``err_cap`` (0.3 m). D: total footstep change
sum_i |p_i - p_i,plan| [m]. **Why it is a smooth stand-in for "recovered"**: a robot that
recovers has a small time-averaged DCM error that falls smoothly as the parameters help
it; one that falls earns ``err_cap`` for every tick it is on the ground, so falling later
is better and never falling best; the log keeps the gradient of the failing pushes O(1).
**When a rollout falls**, the robot freezes (its last finite state, no NaN), the gradient
comes from the ticks before the fall (the pre-fall dynamics is smooth in theta), and the
loss jumps by (err_cap^2 - e^2) / n_ticks each time the fall moves by one tick: the
objective is piecewise smooth, like the LIP tuner's (step limits, projections).

**The ladder objective** (``ladder`` set, :func:`ladder_area`) scores what the Fig. 5 sweep
measures instead: per direction, the pushes ``ladder x boundary`` are a rung ladder, and
the soft maximum recoverable push J_d = b_d sum_k df_k prod_{i<=k} s_i (df_k the rung
spacing, s the survival of a rung: 1 if the robot stands ``horizon`` s after the push,
``fall_credit`` x the fraction of the horizon it stood if it fell) is the sweep's "last
level below the first failure" with partial credit for falling later. Loss:
``-log(mean J^2 / mean b^2) + w_worst mean relu(1 - J/b) + w_dev small term``, the
negative log area ratio plus the shortfall below the measured boundary (the "no direction
worse" aim). It is piecewise constant in theta (falls move by ticks), so it has a gradient
only after Gaussian smoothing (:mod:`dcmjax.smoothed_grad`). With ``max_drop`` a guard
of the aim joins it: a push per direction at b - max_drop that must stand
(:func:`dcmjax.ladder.floor_penalty`), and :func:`tune` returns the best step that keeps it.

**Gradients by forward mode** (``jax.jacfwd``, 7 tangents): cost about (1 + 7 / 3) x the
primal per step with O(1) memory in the horizon, exact, and available whatever the
model's solver iterations (MJX's reverse mode needs ``opt.iterations = 1``, which would
change the robot's physics, plus checkpointed scans over ~1600 ticks). With 7
parameters forward mode is the cheaper and the more faithful choice.
"""

from __future__ import annotations

import json
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .ladder import (check_ladder, check_max_drop, check_w_worst, floor_kept, floor_penalty,  # noqa: F401
                     guarded_rank, ladder_area)
from .sim.common import Push
from .sweep import SweepConfig
from .walk_params import (K_MAX, K_MIN, NAMES, OPTIONAL_LEAVES, SHARE_LEAVES, SW_MAX, SW_MIN, apply_params,  # noqa: F401
                          check_freeze, check_share_start, export_params, freeze, from_params, load_params_for,
                          to_params, with_foot_shift_leaf, check_foot_shift_start, with_replan_leaf, with_share_leaf,
                          with_step_vel_mix_leaf)


class WalkTuneConfig(NamedTuple):
    directions: int = 8
    factors: tuple = (0.85, 1.1)
    small_factor: float = 0.3
    push_step: int = 3
    push_time: float = 0.05
    push_duration: float = 0.1
    horizon: float = 1.0  # [s] simulated after the push start
    n_steps: int = 8  # walking steps of the plan
    err_scale: float = 0.02  # [m]
    err_cap: float = 0.3  # [m] the error a fallen tick counts as
    dev_scale: float = 0.01  # [m]
    w_dev: float = 1.0
    # () : the DCM-error objective above; ascending factors of the boundary: the ladder
    # objective (:func:`ladder_area`), which needs the smoothed gradient
    ladder: tuple = ()
    fall_credit: float = 0.5  # ladder: a fall at the horizon's end counts as this much survival
    w_worst: float = 1.0  # ladder: weight of the shortfall below the measured boundary
    # ladder: [N s] guard "no direction below its boundary by more than this": one more push per
    # direction at b - max_drop, whose falls are an exact penalty (:func:`floor_penalty`);
    # :func:`tune` returns the best step where every such push stands. None: no guard
    max_drop: float | None = None
    guard_levels: int = 1  # the guard's pushes per direction: b - max_drop - k x the sweep's resolution, k < this
    replan: float = 0.0  # the walk's GeneratorParams.replan (0: the paper's; not tuned)
    t_ss: float | None = None  # [s] the walk's single / double support (None: the robot's)
    t_ds: float | None = None
    # [s] offsets of the push start around push_time: each boundary push runs at every one
    # (:func:`jitter_offsets`); the ladder's J is then the mean over them, the ensemble a
    # ``--validate-ensemble`` reading takes the median of. (): one push time
    push_jitter: tuple = ()


SMALL_CONFIG = WalkTuneConfig(directions=1, factors=(1.0,), small_factor=0.0, push_step=1, horizon=0.3, n_steps=4)


def boundary_of(results_json: str, directions_deg) -> np.ndarray:
    """The measured max recoverable push with stepping [N s] at ``directions_deg``,
    interpolated (periodically) from a Fig. 5 results.json."""
    doc = json.load(open(results_json))
    d = np.asarray(doc["directions_deg"], float)
    v = np.asarray(doc["max_push_ns"]["ankle+step"], float)
    return np.interp(np.asarray(directions_deg, float), d, v, period=360.0)


class WalkObjective(NamedTuple):
    value: object  # theta -> (loss, aux)
    robot: object
    base: object  # TscParams
    config: WalkTuneConfig
    pushes: dict  # numpy: direction_deg, impulse_ns, small (bool)
    dtype: object
    fixed: dict = {}  # theta leaves held at these values (:func:`freeze`); value() takes the others


def make_objective(robot, boundary_ns, cfg: WalkTuneConfig = WalkTuneConfig(), base=None) -> WalkObjective:
    """The (unjitted) loss ``theta -> (loss, aux)`` over a fixed batch of pushes.

    boundary_ns: (cfg.directions,) measured max recoverable push [N s] per direction
    (directions evenly spaced from 0 deg). aux: per push 'ebar' [m], 'footstep_change' [m],
    'fallen'."""
    from .robots import load_robot
    from .sim import mjx_walk_tsc as W
    from .sim.common import check_push_setting

    robot = load_robot(robot)
    d0, feet, p0 = W.walk_setup(robot, cfg.n_steps, t_ss=cfg.t_ss, t_ds=cfg.t_ds)
    base = p0 if base is None else base
    if cfg.replan:
        base = base._replace(gen=base.gen._replace(replan=cfg.replan))
    gait = base.gen.gait
    check_push_setting(feet, cfg.push_step, cfg.push_time, float(gait.t_ss), cfg.push_duration, cfg.horizon)
    offsets = tuple(float(o) for o in cfg.push_jitter) or (0.0,)
    if cfg.push_jitter:
        check_push_times(cfg.push_time + np.asarray(offsets), float(gait.t_ss), "push_jitter")
    dtype = d0.qpos.dtype
    dirs = np.arange(cfg.directions) * 360.0 / cfg.directions
    boundary = np.broadcast_to(np.asarray(boundary_ns, float), (cfg.directions,))
    if cfg.ladder:
        check_ladder(cfg.ladder)
        check_w_worst(cfg.w_worst)
        check_max_drop(cfg.max_drop, cfg.guard_levels)
        big = [(d, f * j, o) for d, j in zip(dirs, boundary) for f in cfg.ladder for o in offsets]  # direction-major
    else:
        big = [(d, f * j, o) for f in cfg.factors for d, j in zip(dirs, boundary) for o in offsets]
    guard = []
    if guarded(cfg):
        res = SweepConfig().resolution  # [N s] the strict sweep's level spacing
        guard = [(d, max(j - cfg.max_drop - k * res, 0.0), o) for d, j in zip(dirs, boundary)
                 for k in range(cfg.guard_levels) for o in offsets]  # direction-major
    small = [(d, cfg.small_factor * j, 0.0) for d, j in zip(dirs, boundary)] if cfg.small_factor > 0 else []
    rows = big + guard + small
    is_small = np.array([False] * (len(big) + len(guard)) + [True] * len(small))
    t_push = gait.single_support_start(cfg.push_step) + cfg.push_time
    n_ticks = int(round((t_push + max(0.0, *offsets) + cfg.horizon) / float(robot.mj.opt.timestep)))
    dirs_rad = jnp.asarray(np.deg2rad([r[0] for r in rows]), dtype)
    imps = jnp.asarray([r[1] for r in rows], dtype)
    t_pushes = jnp.asarray([t_push + r[2] for r in rows], dtype)
    feet_j = jnp.asarray(feet, dtype)
    small_j = jnp.asarray(is_small)
    boundary_j = jnp.asarray(boundary, dtype)
    cast = lambda x: jnp.asarray(x, dtype)

    def one(params, direction, impulse, t_start):
        p = params._replace(push=Push(direction, impulse, t_start, cast(cfg.push_duration)))
        res, _ = W.rollout(robot, p, feet_j, n_ticks, d0, record=False)
        se2 = jnp.square(res.xi_err_rms) * res.ok_ticks
        ebar = jnp.sqrt((se2 + (n_ticks - res.ok_ticks) * cfg.err_cap**2) / n_ticks)
        change = jnp.sum(jnp.sqrt(jnp.sum((res.footsteps[:, :2] - feet_j[:, :2]) ** 2, axis=-1) + 1e-18))
        return ebar, change, res.fallen, res.t_fall

    def value(theta):
        theta = {k: cast(v) for k, v in theta.items()}
        params = apply_params(base, to_params(theta, robot))
        ebar, change, fallen, t_fall = jax.vmap(one, in_axes=(None, 0, 0, 0))(params, dirs_rad, imps, t_pushes)
        # each push's share of the loss (their sum is the loss; the gradient check reads them)
        small_terms = cfg.w_dev * change / cfg.dev_scale / max(1, len(small))
        dev = jnp.sum(jnp.where(small_j, change, 0.0)) / max(1, len(small))
        extra = {}
        if cfg.ladder:  # the boundary pushes' share is not per push: their terms are 0
            n_big, n_guard = len(big), len(guard)
            credit = cfg.fall_credit * jnp.clip((t_fall - t_pushes) / cfg.horizon, 0.0, 1.0)
            surv_all = jnp.where(fallen, credit, 1.0)
            survival = surv_all[:n_big]
            j_soft, robust = ladder_area(survival.reshape(cfg.directions, len(cfg.ladder), len(offsets)), boundary_j,
                                         cfg.ladder, cfg.w_worst)
            terms = jnp.where(small_j, small_terms, 0.0)
            extra = {"survival": survival, "j_soft": j_soft}
            if guard:  # the floor pushes: every fall there is a violation of the guard
                shape = (cfg.directions, cfg.guard_levels, len(offsets))
                robust = robust + floor_penalty(surv_all[n_big:n_big + n_guard].reshape(shape))
                # per direction: the floor pushes that fall (a fraction where some push times fall)
                extra["floor_fallen"] = jnp.sum(jnp.mean(fallen[n_big:n_big + n_guard].reshape(shape), axis=-1), axis=-1)
        else:
            terms = jnp.where(small_j, small_terms, jnp.log1p(ebar / cfg.err_scale) / max(1, len(big)))
            robust = jnp.sum(jnp.where(small_j, 0.0, terms))
        loss = robust + cfg.w_dev * dev / cfg.dev_scale
        return loss, {**extra, "robust": robust, "deviation": dev, "ebar": ebar, "footstep_change": change, "fallen": fallen,
                      "t_fall": t_fall, "terms": terms}

    pushes = {"direction_deg": [float(r[0]) for r in rows], "impulse_ns": [float(r[1]) for r in rows],
              "small": is_small.tolist(), **({"push_offset_s": [r[2] for r in rows]} if cfg.push_jitter else {}),
              **({"floor": [len(big) <= i < len(big) + len(guard) for i in range(len(rows))]} if guard else {})}
    return WalkObjective(value, robot, base, cfg, pushes, dtype)


def combine_objectives(objectives) -> WalkObjective:
    """One objective over several settings of the same robot (e.g. another gait and push
    time beside the Fig. 5 setting, so that the parameters are not fitted to one walk):
    loss = the mean of the settings' losses. aux: per-push arrays concatenated in order
    (``terms`` scaled by 1 / the number of settings, so that they still sum to the loss),
    scalars ('robust', 'deviation') averaged; ``pushes`` gains 'setting' (the index of each
    push's objective). The first objective's robot, base parameters and config name it.
    Each setting runs its own rollouts (one program holds them all under ``jit``)."""
    objs = list(objectives)
    if not objs:
        raise ValueError("objectives: at least one is needed")
    if any(o.config.ladder != objs[0].config.ladder for o in objs):
        raise ValueError("objectives: every setting needs the same ladder (or none)")
    if len(objs) == 1:
        return objs[0]
    n = len(objs)

    def value(theta):
        parts = [o.value(theta) for o in objs]
        aux = {}
        for key in parts[0][1]:
            vals = [p[1][key] for p in parts]
            if jnp.ndim(vals[0]) == 0:
                aux[key] = sum(vals) / n
            else:
                aux[key] = jnp.concatenate([v / n for v in vals] if key == "terms" else vals)
        return sum(p[0] for p in parts) / n, aux

    pushes = {key: [x for o in objs for x in o.pushes[key]] for key in objs[0].pushes}
    pushes["setting"] = [i for i, o in enumerate(objs) for _ in o.pushes["impulse_ns"]]
    return objs[0]._replace(value=value, pushes=pushes)


def jitter_offsets(k, dt, field: str = "push_jitter") -> tuple:
    """``k`` push-start offsets [s], ``dt`` apart and centred on 0 (the objective's
    ``push_jitter``, a validation ensemble's); ValueError naming ``field`` unless k >= 2 is
    an integer and dt > 0."""
    if not (np.isfinite(k) and float(k) == int(k) and k >= 2 and np.isfinite(dt) and dt > 0):
        raise ValueError(f"{field}: K >= 2 push times and a spacing DT > 0 [s], got {k:g} {dt:g}")
    return tuple(round(float(o), 9) for o in (np.arange(int(k)) - (int(k) - 1) / 2.0) * dt)


def check_push_times(times, t_ss: float, field: str) -> None:
    """ValueError naming ``field`` unless every push start time [s] (relative to the start
    of the pushed single support) is finite and lies in that single support [0, t_ss)."""
    t = np.asarray(times, float)
    if not (np.all(np.isfinite(t)) and t.min() >= 0 and t.max() < t_ss):
        raise ValueError(f"{field}: the push times {np.round(t, 4).tolist()} s must lie in the single support "
                         f"[0, {t_ss:g}) s; take fewer or closer ones")


def guarded(cfg: WalkTuneConfig) -> bool:
    """Whether the objective carries the ``max_drop`` guard (the ladder objective only)."""
    return bool(cfg.ladder) and cfg.max_drop is not None


def value_and_jacfwd(obj: WalkObjective):
    """Jitted ``theta -> (loss, grad, aux)``, the gradient by forward mode (the MJX tuners'
    one implementation, :func:`dcmjax.tune.mjx_value_and_jacfwd`)."""
    from .tune import mjx_value_and_jacfwd

    return mjx_value_and_jacfwd(obj)


def directional_check(obj: WalkObjective, theta, direction, h: float = 1e-4) -> dict:
    """jvp of the loss along ``direction`` (dict like theta) vs the central difference
    (f(theta + h v) - f(theta - h v)) / 2h, in one jitted call. Run it in float64.

    The loss is piecewise smooth: where a push falls at theta + h v and not at theta - h v
    (or at another tick) the difference measures a jump, not a derivative. So the check is
    also made per push: ``smooth`` compares the jvp and the difference of the sum of the
    pushes whose fall outcome and fall tick are the same at both ends (``n_smooth`` of
    ``n_pushes``), ``per_push_max_rel_err`` the worst of them one by one (pushes with a
    derivative above 1e-6)."""
    if obj.config.ladder:
        raise ValueError("ladder: the ladder objective is piecewise constant; it has no jvp to check")
    theta = {k: jnp.asarray(v, obj.dtype) for k, v in theta.items()}
    v = {k: jnp.asarray(direction.get(k, 0.0), obj.dtype) for k in theta}
    terms = lambda th: obj.value(th)[1]["terms"]

    @jax.jit
    def both(th, v):
        _, jvp = jax.jvp(terms, (th,), (v,))
        _, a_plus = obj.value({k: th[k] + h * v[k] for k in th})
        _, a_minus = obj.value({k: th[k] - h * v[k] for k in th})
        return jvp, a_plus, a_minus

    jvp, a_plus, a_minus = jax.tree_util.tree_map(np.asarray, both(theta, v))
    fd = (a_plus["terms"] - a_minus["terms"]) / (2 * h)
    same = (a_plus["fallen"] == a_minus["fallen"]) & (a_plus["t_fall"] == a_minus["t_fall"])
    ad_all, fd_all = float(jvp.sum()), float(fd.sum())
    ad_s, fd_s = float(jvp[same].sum()), float(fd[same].sum())
    big = same & (np.abs(fd) > 1e-6)
    per = np.abs(jvp[big] - fd[big]) / np.abs(fd[big])
    return {"jvp": ad_all, "fd": fd_all, "abs_err": abs(ad_all - fd_all),
            "rel_err": abs(ad_all - fd_all) / max(abs(fd_all), 1e-12), "h": h,
            "n_pushes": int(len(same)), "n_smooth": int(same.sum()),
            "smooth": {"jvp": ad_s, "fd": fd_s, "rel_err": abs(ad_s - fd_s) / max(abs(fd_s), 1e-12)},
            "per_push_max_rel_err": float(per.max()) if per.size else None}


def _entry(obj):
    def entry(step, loss, gnorm, aux, theta, wall):
        theta = {**obj.fixed, **theta}  # every leaf: the log and the returned best theta are whole
        return {"step": step, "loss": float(loss), "grad_norm": None if gnorm is None else float(gnorm),
                "robust": float(aux["robust"]), "deviation_m": float(aux["deviation"]),
                "fallen": int(np.sum(np.asarray(aux["fallen"]))),
                **({"area_soft": float(np.pi * np.mean(np.asarray(aux["j_soft"]) ** 2))} if "j_soft" in aux else {}),
                **({"j_soft_ns": np.asarray(aux["j_soft"]).tolist(),
                    "floor_falls": float(np.sum(np.asarray(aux["floor_fallen"]))),
                    "floor_fallen": np.asarray(aux["floor_fallen"]).tolist()} if "floor_fallen" in aux else {}),
                **export_params(theta, obj.robot),
                "theta": {k: float(v) for k, v in theta.items()}, "wall_s": wall}

    return entry


def best_logged(obj: WalkObjective, log):
    """``(index, theta)``: the logged entry that :func:`tune` would return among ``log`` (a
    checkpoint's entries), without evaluating another: the lowest loss, or with the guard
    (floor falls, loss), among the accepted entries. For a run its time limit killed; theta
    holds every leaf as floats."""
    from .optim import best_index

    if not log:
        raise ValueError("log: no logged step to choose from")
    k = best_index(log, log_rank(obj.config))
    return k, dict(log[k]["theta"])


def log_rank(cfg: WalkTuneConfig):
    """How :func:`tune` orders its log entries (the lowest wins): with the guard (floor
    falls, loss), else None (the loss)."""
    return guarded_rank if guarded(cfg) else None


def tune(obj: WalkObjective, theta0=None, steps: int = 20, lr: float = 0.1, progress: bool = True, vg=None,
         checkpoint=None, resume=None, backtracks: int | None = None):
    """The package's optax loop (:func:`dcmjax.optim.optax_loop`) with forward-mode gradients.
    ``checkpoint(doc)``, if given, gets after every step a JSON-ready dict (``log``,
    ``theta``, ``opt_state`` leaves); pass such a dict back as ``resume`` to go on from it.
    With a frozen objective (:func:`freeze`) ``theta0`` holds the free leaves and the
    returned theta every leaf. Returns (best theta, log): the lowest loss, or with the
    ladder's ``max_drop`` guard the lowest loss among the steps where every floor push (of
    every setting) stands, the fewest falls there if none does. ``backtracks`` (guarded runs
    only): a step where a floor push falls that stood at the start is taken back and
    retried at half length, up to this many times in a row (:func:`dcmjax.ladder.floor_kept`)."""
    import optax

    from .optim import check_backtracks, checkpoint_leaves, make_optimizer, optax_loop, restore_leaves

    if backtracks is not None:
        check_backtracks(backtracks)
        if not guarded(obj.config):
            raise ValueError("backtracks: takes back steps that break the max_drop guard; the objective has none")
    theta = from_params(obj.robot) if theta0 is None else theta0
    theta = {k: jnp.asarray(v, obj.dtype) for k, v in theta.items() if k not in obj.fixed}
    vg = value_and_jacfwd(obj) if vg is None else vg
    opt = make_optimizer(lr)
    state = None
    if resume is not None:
        theta_r = {k: jnp.asarray(resume["theta"][k], obj.dtype) for k in theta}
        state = (resume["log"], theta_r, restore_leaves(opt.init(theta_r), resume["opt_state"]))
    on_step = None
    if checkpoint is not None:
        on_step = lambda log, th, st: checkpoint({"log": log, "theta": {k: float(v) for k, v in th.items()},
                                                  "opt_state": checkpoint_leaves(st)})

    def update(th, st):
        loss, g, aux = vg(th)
        upd, st = opt.update(g, st, th)
        return optax.apply_updates(th, upd), st, loss, optax.tree.norm(g), aux

    entry = _entry(obj)

    def final_entry(th):
        loss, _, aux = vg(th)
        return entry(steps, loss, None, aux, th, 0.0)

    return optax_loop(update, theta, opt.init(theta), steps, entry, final_entry, "tune-mjx-walk",
                      ("foot_length", "k_xi", "vel_mix"), progress, on_step, state,
                      log_rank(obj.config), None if backtracks is None else floor_kept,
                      backtracks or 0)
