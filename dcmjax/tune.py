"""Gradient-based tuning of the virtual foot and the DCM gain on the LIP simulator.

The virtual foot decides *when* to step: a small one steps early (more robust to large
pushes), a large one lets the ankle absorb small pushes without moving the footsteps
(the reason it exists). This module trades the two off with ``jax.value_and_grad``
through the LIP rollout (``lax.scan``) and an optax loop.

Parameters
----------
``theta`` is an unconstrained dict pytree, mapped by :func:`to_params`:

* ``foot_l``, ``foot_w`` -> virtual-foot half-length ``l = L_MAX u(.)`` and
  half-width ``w = W_MAX u(.)``, ``u = eps + (1 - 2 eps) sigmoid``, eps = 1e-6, so
  0 < l < 0.095 m and 0 < w < 0.0475 m: strictly inside the real foot (19 x 9.5 cm) for
  any theta, even where the sigmoid rounds to 0 or 1 (|theta| > ~37 in float64);
* ``k_xi`` -> ``K_xi = K_MIN + (K_MAX - K_MIN) sigmoid(.)`` in [0.5, 20] 1/s (same gain on
  x, y, z);
* ``swing_speed`` (optional, only if present in theta) -> [0.5, 6] m/s.

:func:`from_params` inverts the map (the paper's 10 x 6 cm foot and K_xi = 3 by default).

Objective (:func:`make_objective`)
----------------------------------
A fixed batch of pushes, all starting in the single support of step 3 (as the Fig. 5
sweep: :class:`dcmjax.sim.LipSweepBackend` builds the push-free prefix once, every push
branches from it):

* **large pushes**: ``directions`` evenly spaced directions, impulses
  ``factor * J_paper(direction)`` for ``factor in large_factors`` (default 0.9, 1.0, 1.1),
  where ``J_paper`` is the measured maximum recoverable push of the paper's parameters
  (``PAPER_BOUNDARY_NS``, 12 directions, interpolated): pushes around the recoverable
  boundary, where a parameter change decides between recovery and a fall;
* **small pushes**: the same directions, impulses ``small_impulses`` (default 5, 10 N s).

    loss = w_robust * R + w_dev * D / dev_scale

    R = mean over large pushes of log(1 + ebar / err_scale),
        ebar = time average over the horizon of |xi - xi_ref| (DCM error w.r.t. the
        reference of the adjusted plan, xy) [m];
    D = mean over small pushes of sum_i |p_i,final - p_i,plan| (total footstep change) [m].

Defaults: w_robust = 1, w_dev = 1, err_scale = 0.02 m, dev_scale = 0.01 m (1 cm of total
footstep change under a small push costs as much as a factor e in the DCM error of the
boundary pushes).

**Why this loss and not the sweep's survival flag.** The simulator freezes a fallen robot
(``jnp.where`` on the fall flag), and the flag itself is a step function: both have zero
gradient. For the objective the fall criteria are switched off (``xi_fall`` and
``leg_reach`` set to 1e3 m: a LIP has no physical limit that makes the rollout invalid,
and the horizon is short), so a failing robot keeps diverging and its error keeps
depending smoothly on the parameters. The divergence is exponential (e^{t/b}, b = 0.3 s),
hence the *log* of the error: a failing push contributes ~t/b + log(amplitude), whose
gradient (the relative sensitivity of the divergent mode) stays O(1) instead of
blowing up with the horizon, while a recovered push contributes ~ebar/err_scale, which
still rewards a faster recovery. The time average (rather than the final or maximum
error) smooths over the discrete events (touchdowns, clipping at the step limits) and
uses every tick. The horizon (default 1.5 s after the push start, 1500 ticks: the
pushed step and two more) covers the adjustment and the touchdowns it causes.

The push-free prefix (standing, start phase, two steps) is simulated once with the
nominal parameters and treated as a constant: without a push the LIP tracks the plan
up to the zero-order hold of the VRP (errors ~1e-9 m), so it does not depend on theta.

The objective is piecewise smooth: the ankle-set projection, the step limits and the
real-foot CoP cap switch between smooth pieces, and a small push starts to move the
footsteps only once the virtual foot is small enough (D has zero gradient before that).
Central finite differences agree with autodiff away from those switches
(:func:`check_gradients`).
"""

from __future__ import annotations

import functools
import json
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon
from .gait import FootShape
from .optim import checkpoint_leaves, make_optimizer, optax_loop, restore_leaves  # noqa: F401 (re-exported)
from .sim.common import Push
from .sim.lip import LipParams, LipSweepBackend, lip_default_params, lip_rollout

L_MAX = 0.095  # real foot half-length [m]
W_MAX = 0.0475  # real foot half-width [m]
K_MIN, K_MAX = 0.5, 20.0  # DCM gain bounds [1/s]
S_MIN, S_MAX = 0.5, 6.0  # swing speed bounds [m/s]
_EPS = 1e-6  # the virtual foot's half-sizes lie in [eps, 1 - eps] x the real foot's: strictly inside

# Maximum recoverable push [N s] of the paper's parameters (10 x 6 cm, K_xi = 3), ankle +
# stepping, LIP backend, from `python -m experiments.fig5_polar_sweep --backend lip
# --directions 12` (1 N s resolution), directions 0, 30, ..., 330 deg.
PAPER_BOUNDARY_NS = np.array([30.0, 34.0, 27.0, 23.0, 27.0, 47.0, 49.0, 33.0, 19.0, 16.0, 19.0, 31.0])
PAPER_INIT = (0.10, 0.06, 3.0)  # the paper's virtual foot (full length, width) [m] and K_xi [1/s]
EVAL_IMPULSES = (2.5, 5.0, 7.5, 10.0)  # small pushes of :func:`footstep_deviation` [N s], the paper's setting


def _logit(p):
    p = np.clip(np.asarray(p, float), 1e-12, 1 - 1e-12)
    return float(np.log(p) - np.log1p(-p))


def _half_sole(sole):
    """(half-length, half-width) [m] of the real foot: ``sole`` (full length, width) or the paper's."""
    return (L_MAX, W_MAX) if sole is None else (0.5 * float(sole[0]), 0.5 * float(sole[1]))


def to_constrained(theta, sole=None) -> dict:
    """theta -> {'half_length', 'half_width', 'k_xi'[, 'swing_speed']} (constrained values);
    ``sole``: the real foot (full length, width) [m] the virtual foot stays inside (default:
    the paper's 19 x 9.5 cm)."""
    s = jax.nn.sigmoid
    l_max, w_max = _half_sole(sole)
    inner = lambda x: _EPS + (1.0 - 2.0 * _EPS) * s(x)  # in [eps, 1 - eps] even where sigmoid rounds to 0 or 1
    out = {"half_length": l_max * inner(theta["foot_l"]), "half_width": w_max * inner(theta["foot_w"]),
           "k_xi": K_MIN + (K_MAX - K_MIN) * s(theta["k_xi"])}
    if "swing_speed" in theta:
        out["swing_speed"] = S_MIN + (S_MAX - S_MIN) * s(theta["swing_speed"])
    return out


def to_params(theta, base: LipParams, sole=None) -> LipParams:
    """Constrained LipParams from the unconstrained theta (other fields from ``base``)."""
    c = to_constrained(theta, sole)
    dtype = jnp.result_type(base.gen.k_xi)
    foot = FootShape(polygon.rectangle(c["half_length"], c["half_width"]).astype(dtype))
    gen = base.gen._replace(foot=foot, k_xi=(c["k_xi"] * jnp.ones(3)).astype(dtype))
    p = base._replace(gen=gen)
    if "swing_speed" in theta:
        p = p._replace(swing_speed=jnp.asarray(c["swing_speed"], dtype))
    return p


def from_params(foot_length: float = PAPER_INIT[0], foot_width: float = PAPER_INIT[1], k_xi: float = PAPER_INIT[2],
                swing_speed: float | None = None, sole=None) -> dict:
    """Initial theta for a virtual foot of FULL length/width [m], gain K_xi [1/s] (and,
    if given, a tuned swing speed [m/s]). Default: the paper's 10 x 6 cm, K_xi = 3."""
    l_max, w_max = _half_sole(sole)
    if not (0 < foot_length < 2 * l_max and 0 < foot_width < 2 * w_max):
        raise ValueError(f"foot: must lie strictly inside the real foot {2 * l_max:g} x {2 * w_max:g} m, "
                         f"got {foot_length} x {foot_width}")
    if not K_MIN < k_xi < K_MAX:
        raise ValueError(f"k_xi: must lie in ({K_MIN}, {K_MAX}), got {k_xi}")
    un = lambda r: (r - _EPS) / (1.0 - 2.0 * _EPS)
    th = {"foot_l": _logit(un(0.5 * foot_length / l_max)), "foot_w": _logit(un(0.5 * foot_width / w_max)),
          "k_xi": _logit((k_xi - K_MIN) / (K_MAX - K_MIN))}
    if swing_speed is not None:
        if not S_MIN < swing_speed < S_MAX:
            raise ValueError(f"swing_speed: must lie in ({S_MIN}, {S_MAX}), got {swing_speed}")
        th["swing_speed"] = _logit((swing_speed - S_MIN) / (S_MAX - S_MIN))
    return {k: jnp.asarray(v) for k, v in th.items()}


def export_params(theta, sole=None) -> dict:
    """JSON-ready {'foot_length', 'foot_width' (FULL lengths [m]), 'k_xi'[, 'swing_speed']}."""
    c = {k: float(v) for k, v in to_constrained(theta, sole).items()}
    out = {"foot_length": 2 * c["half_length"], "foot_width": 2 * c["half_width"], "k_xi": c["k_xi"]}
    if "swing_speed" in c:
        out["swing_speed"] = c["swing_speed"]
    return out


class TuneConfig(NamedTuple):
    """Batch, horizon and weights of the objective (see the module docstring)."""

    directions: int = 8
    large_factors: tuple = (0.9, 1.0, 1.1)
    small_impulses: tuple = (5.0, 10.0)
    horizon: float = 1.5  # simulated time after the push start [s]
    w_robust: float = 1.0
    w_dev: float = 1.0
    err_scale: float = 0.02  # [m]
    dev_scale: float = 0.01  # [m]
    push_step: int = 3
    push_time: float = 0.05
    push_duration: float = 0.1
    boundary_ns: tuple = ()  # the boundary [N s] at the ``directions`` directions (empty: the paper's)


SMALL_CONFIG = TuneConfig(directions=4, large_factors=(1.0,), small_impulses=(10.0,), horizon=0.8)


def paper_boundary(directions_deg) -> np.ndarray:
    """PAPER_BOUNDARY_NS interpolated (periodically) at the given directions [deg]."""
    grid = np.arange(12) * 30.0
    return np.interp(np.mod(directions_deg, 360.0), np.append(grid, 360.0), np.append(PAPER_BOUNDARY_NS, PAPER_BOUNDARY_NS[0]))


def push_batch(cfg: TuneConfig):
    """(directions [rad], impulses [N s], is_large) of the objective's fixed batch."""
    deg = np.arange(cfg.directions) * 360.0 / cfg.directions
    if cfg.boundary_ns:
        if len(cfg.boundary_ns) != cfg.directions:
            raise ValueError(f"boundary_ns: expected {cfg.directions} values (one per direction), got {len(cfg.boundary_ns)}")
        jb = np.asarray(cfg.boundary_ns, float)
    else:
        jb = paper_boundary(deg)
    dl = [np.deg2rad(d) for f in cfg.large_factors for d in deg]
    jl = [f * j for f in cfg.large_factors for j in jb]
    ds = [np.deg2rad(d) for _ in cfg.small_impulses for d in deg]
    js = [j for j in cfg.small_impulses for _ in deg]
    return np.array(dl + ds), np.array(jl + js), np.array([True] * len(dl) + [False] * len(ds))


class Objective(NamedTuple):
    """``value(theta) -> (loss, aux)``; ``base``: the LipParams the theta is applied to."""

    value: object
    base: LipParams
    config: TuneConfig
    backend: LipSweepBackend
    sole: tuple | None = None  # the real foot (full length, width) [m] bounding the virtual foot


def make_objective(cfg: TuneConfig = TuneConfig(), base: LipParams | None = None, dtype=None, sole=None,
                   step_length: float = 0.15, width: float = 0.2) -> Objective:
    """Build the (unjitted) objective ``theta -> (loss, aux)`` for a fixed push batch.

    base: the LipParams (default: the paper's); sole: the real foot (full length, width) [m]
    the virtual foot stays inside (default: the paper's); step_length, width [m]: the walk.

    aux: {'robust': R, 'deviation': D [m], 'ebar': per-large-push mean error [m],
    'final_err': per-large-push final DCM error [m]}.
    """
    dtype = dtype or jnp.result_type(float)
    base = base if base is not None else lip_default_params()
    be = LipSweepBackend(base, step_length=step_length, width=width, push_step=cfg.push_step, push_time=cfg.push_time,
                         duration=cfg.push_duration, settle=max(cfg.horizon, cfg.push_duration + 0.01), dtype=dtype)
    # objective-only: no fall freeze within the horizon (see the module docstring)
    obj_base = be.params._replace(xi_fall=jnp.asarray(1e3, dtype), leg_reach=jnp.asarray(1e3, dtype))
    dirs, imps, large = push_batch(cfg)
    dirs, imps = jnp.asarray(dirs, dtype), jnp.asarray(imps, dtype)
    n_ticks = int(round(cfg.horizon / float(be.params.dt)))
    state0 = jax.lax.stop_gradient(be.state0)
    feet, k0, t_push, dur = be.feet, be.k0, be.t_push, cfg.push_duration

    def one(params, direction, impulse):
        push = Push(direction, impulse, jnp.asarray(t_push, dtype), jnp.asarray(dur, dtype))
        res, st = lip_rollout(params, feet, push, n_ticks, record=True, state0=state0, k0=k0)
        tr = res.trajectory
        e = polygon.safe_norm(tr.xi[:, :2] - tr.xi_ref[:, :2])
        # footstep change from the final state with a zero-safe norm (the rollout's own
        # footstep_change is sqrt(0) for unmoved footsteps: a NaN gradient)
        return jnp.mean(e), e[-1], jnp.sum(polygon.safe_norm(st.gen.footsteps[:, :2] - feet[:, :2]))

    def value(theta):
        params = to_params(theta, obj_base, sole)
        ebar, efin, change = jax.vmap(one, in_axes=(None, 0, 0))(params, dirs, imps)
        robust = jnp.mean(jnp.log1p(ebar[large] / cfg.err_scale))
        dev = jnp.mean(change[~large])
        loss = cfg.w_robust * robust + cfg.w_dev * dev / cfg.dev_scale
        return loss, {"robust": robust, "deviation": dev, "ebar": ebar[large], "final_err": efin[large]}

    return Objective(value, obj_base, cfg, be, None if sole is None else tuple(map(float, sole)))


def check_gradients(objective: Objective, theta, h: float = 1e-5) -> dict:
    """Autodiff vs central finite differences of the loss, per theta entry.

    Returns {name: {'autodiff', 'fd', 'abs_err', 'rel_err'}}. Run it in float64
    (``jax.config.update('jax_enable_x64', True)`` before building the objective).
    """
    f = jax.jit(lambda th: objective.value(th)[0])
    g = jax.jit(jax.grad(lambda th: objective.value(th)[0]))(theta)
    out = {}
    for k in theta:
        tp = {**theta, k: theta[k] + h}
        tm = {**theta, k: theta[k] - h}
        fd = float((f(tp) - f(tm)) / (2 * h))
        ad = float(g[k])
        out[k] = {"autodiff": ad, "fd": fd, "abs_err": abs(ad - fd), "rel_err": abs(ad - fd) / max(abs(fd), 1e-12)}
    return out


def make_update(objective: Objective, optimizer):
    """Jitted ``(theta, opt_state) -> (theta, opt_state, loss, grad_norm, aux)``."""
    import optax

    vg = jax.value_and_grad(objective.value, has_aux=True)

    @jax.jit
    def update(theta, opt_state):
        (loss, aux), g = vg(theta)
        updates, opt_state = optimizer.update(g, opt_state, theta)
        return optax.apply_updates(theta, updates), opt_state, loss, optax.tree.norm(g), aux

    return update


def _lip_entry(k, loss, gnorm, aux, theta, wall, sole=None):
    return {"step": k, "loss": float(loss), "grad_norm": None if gnorm is None else float(gnorm),
            "robust": float(aux["robust"]), "deviation_m": float(aux["deviation"]), **export_params(theta, sole),
            "theta": {kk: float(v) for kk, v in theta.items()}, "wall_s": wall}


def tune(objective: Objective, theta0=None, steps: int = 30, lr: float = 0.05, progress: bool = True):
    """Run the optax loop. Returns (best theta, log); the log has one entry per step with
    the loss, gradient norm and constrained parameters *at the start* of that step, plus
    a final entry (step = steps) for the last theta. The returned theta is the one with
    the lowest logged loss."""
    theta = theta0 if theta0 is not None else from_params(sole=objective.sole)
    dtype = objective.backend.dtype
    theta = {k: jnp.asarray(v, dtype) for k, v in theta.items()}
    opt = make_optimizer(lr)
    value = jax.jit(objective.value)

    entry = functools.partial(_lip_entry, sole=objective.sole)

    def final_entry(th):
        loss, aux = value(th)
        return entry(steps, loss, None, aux, th, 0.0)

    return optax_loop(make_update(objective, opt), theta, opt.init(theta), steps, entry, final_entry,
                      "tune", ("foot_length", "foot_width", "k_xi"), progress)


def _save(path: str, params: dict, log, config: dict) -> dict:
    doc = {"params": params, "log": log, "config": config}
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
    return doc


def save_result(path: str, theta, log, config: dict, sole=None) -> dict:
    """Write {"params": {foot_length, foot_width, k_xi}, "log": [...], "config": {...}}
    (loadable by ``experiments.fig5_polar_sweep --params``); ``sole`` as in :func:`make_objective`."""
    return _save(path, export_params(theta, sole), log, config)


def footstep_deviation(params: LipParams, directions: int = 12, impulses=EVAL_IMPULSES, settle: float = 3.0,
                       step_length: float = 0.15, width: float = 0.2):
    """Evaluation metric, with the simulator's normal fall criteria: mean over
    ``directions`` x ``impulses`` (small pushes, <= 10 N s) of the total footstep change
    sum_i |p_i,final - p_i,plan| [m] and of the largest single change [m], and the
    fraction recovered. Pushes as in the Fig. 5 sweep (step 3, 0.05 s, 0.1 s); the walk's
    ``step_length``, ``width`` [m]."""
    be = LipSweepBackend(params, step_length=step_length, width=width, settle=settle)
    deg = np.arange(directions) * 360.0 / directions
    d = np.deg2rad(np.repeat(deg[None], len(impulses), 0).ravel())
    j = np.repeat(np.asarray(impulses, float), directions)
    run = jax.jit(jax.vmap(lambda di, ji: lip_rollout(
        be.params, be.feet, Push(di, ji, jnp.asarray(be.t_push, be.dtype), jnp.asarray(be.duration, be.dtype)),
        be.n_ticks, state0=be.state0, k0=be.k0)[0]._replace(trajectory=None)))
    r = run(jnp.asarray(d, be.dtype), jnp.asarray(j, be.dtype))
    ch = np.asarray(r.footstep_change)
    return {"mean_total_change_m": float(ch.sum(1).mean()), "mean_max_change_m": float(ch.max(1).mean()),
            "recovered_fraction": float(np.asarray(r.recovered).mean())}


# the standing MJX tuner lives in dcmjax.tune_stand (re-exported here)
from .tune_stand import (  # noqa: E402,F401
    MjxTuneConfig,
    MJX_SMALL_CONFIG,
    mjx_from_params,
    mjx_export_params,
    MjxObjective,
    make_objective_mjx,
    mjx_value_and_jacfwd,
    check_gradients_mjx,
    make_update_mjx,
    tune_mjx,
    save_result_mjx,
)
