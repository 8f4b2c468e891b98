"""Gradient tuning of the *standing* full-body MJX humanoid (K_xi and the joint gains), by
forward mode; the optax loop and the result format are :mod:`dcmjax.tune`'s. (Split out of
:mod:`dcmjax.tune`, which re-exports every name here.)"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .sim.common import Push


# ---------------------------------------------------------------------------------------
# MJX backend: the standing full-body humanoid (dcmjax.sim.mjx_humanoid)
# ---------------------------------------------------------------------------------------
#
# **Which gradient and why.** The humanoid's model uses ``opt.iterations = 2`` (Newton).
# MJX's constraint solver runs inside a ``lax.while_loop`` when iterations > 1, and JAX
# cannot reverse-differentiate a while loop (``jax.grad`` / ``vjp`` raise), so reverse mode
# would need ``iterations = 1`` -- a different (less converged) contact model than the one
# the sweep evaluates. Forward mode (``jax.jvp`` / ``jax.jacfwd``) differentiates a while
# loop fine, costs one tangent per parameter, and the tuner has only a handful of
# parameters (K_xi, kd, optionally kp). The MJX tuner therefore uses ``jax.jacfwd`` on
# the unmodified model.
#
# **Parameters.** ``theta`` = {'k_xi', 'kd'[, 'kp']} = log of the gain (K_xi [1/s], kd
# [N m s/rad], kp [N m/rad]): positive for any theta, and a step in theta is a relative
# change of the gain.
#
# **Objective.** A fixed batch of pushes on the pelvis (default 15 N s backward and
# 15 N s to the left, 0.05 s starting at 0.02 s) and a short horizon (default 150 physics
# steps = 0.3 s, the push inside it):
#
#     loss = mean over pushes and steps of (|xi - ref|^2 + w_cop |cop - ref|^2) / err_scale^2
#
# xi: the DCM, cop: the commanded CoP (after the projection onto the support polygon),
# ref: the standing point (feet midpoint) of the start state, all horizontal [m]. The CoP
# term is the effort proxy: the ankle torque that realises the CoP is m g |cop - c|
# (the rollout does not expose the joint torques). The horizon is short because the
# contact dynamics make the sensitivities grow with time and finite differences stop
# agreeing with autodiff on long rollouts (check_gradients_mjx); a pushed robot that
# falls is frozen by the rollout (zero gradient), so the pushes are kept recoverable.


class MjxTuneConfig(NamedTuple):
    """Push batch, horizon and weights of the MJX objective (see above)."""

    directions_deg: tuple = (180.0, 90.0)  # 180 = backward, 90 = left
    impulses: tuple = (15.0, 15.0)  # [N s], one per direction
    push_start: float = 0.02  # [s]
    push_duration: float = 0.05  # [s]
    n_steps: int = 150  # physics steps (2 ms each)
    err_scale: float = 0.01  # [m]
    w_cop: float = 0.1


MJX_SMALL_CONFIG = MjxTuneConfig(directions_deg=(180.0,), impulses=(15.0,), n_steps=75)


def mjx_from_params(k_xi: float = 3.0, kd: float = 30.0, kp: float | None = None) -> dict:
    """Initial MJX theta (log gains). Default: HumanoidParams' K_xi = 3 1/s, kd = 30."""
    vals = {"k_xi": k_xi, "kd": kd} if kp is None else {"k_xi": k_xi, "kd": kd, "kp": kp}
    for k, v in vals.items():
        if not v > 0:
            raise ValueError(f"{k}: must be > 0, got {v}")
    return {k: jnp.asarray(math.log(v)) for k, v in vals.items()}


def mjx_export_params(theta) -> dict:
    """JSON-ready gains {'k_xi' [1/s], 'kd' [N m s/rad][, 'kp' [N m/rad]]}."""
    return {k: float(jnp.exp(v)) for k, v in theta.items()}


class MjxObjective(NamedTuple):
    """``value(theta) -> (loss, aux)`` on the MJX humanoid; ``base``: HumanoidParams the
    gains are applied to; ``humanoid``: the loaded model; ``d0``: the start state."""

    value: object
    base: object
    config: MjxTuneConfig
    humanoid: object
    d0: object
    dtype: object


def make_objective_mjx(cfg: MjxTuneConfig = MjxTuneConfig(), humanoid="toro", base=None) -> MjxObjective:
    """Build the (unjitted) MJX objective ``theta -> (loss, aux)``.

    aux: {'xi_mse': per-push mean |xi - ref|^2 [m^2], 'cop_mse': per-push mean
    |cop - ref|^2 [m^2], 'final_xi_err': per-push final |xi - ref| [m], 'fallen': per push}.
    The dtype is the simulation's (float64 with ``jax_enable_x64``).
    """
    from .robots import load_robot
    from .sim.mjx_humanoid import rollout, standing_params
    from .sim.mjx_walk_tsc import standing_data
    from .wbc.kinematics import sole_frames

    if len(cfg.directions_deg) != len(cfg.impulses):
        raise ValueError("directions_deg and impulses: must have the same length")
    h = load_robot(humanoid)
    base = base if base is not None else standing_params(h)
    d0 = standing_data(h)
    dtype = d0.qpos.dtype
    sites = np.asarray(sole_frames(h, d0)[0])
    ref = jnp.asarray(0.5 * (sites[0, :2] + sites[1, :2]), dtype)
    dirs = jnp.asarray(np.deg2rad(np.asarray(cfg.directions_deg, float)), dtype)
    imps = jnp.asarray(np.asarray(cfg.impulses, float), dtype)
    start, dur = jnp.asarray(cfg.push_start, dtype), jnp.asarray(cfg.push_duration, dtype)

    def one(params, direction, impulse):
        p = params._replace(push=Push(direction, impulse, start, dur))
        res, _ = rollout(h, p, cfg.n_steps, d0, record=True)
        _, com, xi, cop = res.trace
        e_xi = jnp.sum((xi[:, :2] - ref) ** 2, axis=-1)
        e_cop = jnp.sum((cop - ref) ** 2, axis=-1)
        return jnp.mean(e_xi), jnp.mean(e_cop), jnp.sqrt(e_xi[-1]), res.fallen

    def value(theta):
        gains = {k: jnp.exp(jnp.asarray(v, dtype)) for k, v in theta.items()}
        params = base._replace(**gains)
        xi_mse, cop_mse, fin, fallen = jax.vmap(one, in_axes=(None, 0, 0))(params, dirs, imps)
        loss = jnp.mean(xi_mse + cfg.w_cop * cop_mse) / cfg.err_scale ** 2
        return loss, {"xi_mse": xi_mse, "cop_mse": cop_mse, "final_xi_err": fin, "fallen": fallen}

    return MjxObjective(value, base, cfg, h, d0, dtype)


def mjx_value_and_jacfwd(objective: MjxObjective):
    """Jitted ``theta -> (loss, grad (dict like theta), aux)``, the gradient by forward mode
    (``jax.jacfwd``: one tangent per parameter; reverse mode is unavailable through the
    model's iterations=2 while-loop solver, see above)."""
    def f(theta):
        loss, aux = objective.value(theta)
        return loss, (loss, aux)

    jf = jax.jacfwd(f, has_aux=True)

    @jax.jit
    def vg(theta):
        g, (loss, aux) = jf(theta)
        return loss, g, aux

    return vg


def check_gradients_mjx(objective: MjxObjective, theta, h: float = 1e-4, value_and_grad=None) -> dict:
    """Forward-mode autodiff (jacfwd) vs central finite differences of the MJX loss, per
    theta entry (theta = log gains, so h is a relative step of the gain).

    Returns {name: {'autodiff', 'fd', 'abs_err', 'rel_err'}}. Run it in float64.
    ``value_and_grad``: a :func:`mjx_value_and_jacfwd` function to reuse (its loss output
    also serves the finite differences, so only one function is compiled).
    """
    vg = value_and_grad if value_and_grad is not None else mjx_value_and_jacfwd(objective)
    dtype = objective.dtype
    theta = {k: jnp.asarray(v, dtype) for k, v in theta.items()}
    _, g, _ = vg(theta)
    out = {}
    for k in theta:
        fp = float(vg({**theta, k: theta[k] + h})[0])
        fm = float(vg({**theta, k: theta[k] - h})[0])
        fd = (fp - fm) / (2 * h)
        ad = float(g[k])
        out[k] = {"autodiff": ad, "fd": fd, "abs_err": abs(ad - fd), "rel_err": abs(ad - fd) / max(abs(fd), 1e-12)}
    return out


def make_update_mjx(objective: MjxObjective, optimizer, value_and_grad=None):
    """Jitted ``(theta, opt_state) -> (theta, opt_state, loss, grad_norm, aux)`` (jacfwd)."""
    import optax

    vg = value_and_grad if value_and_grad is not None else mjx_value_and_jacfwd(objective)

    def update(theta, opt_state):
        loss, g, aux = vg(theta)
        updates, new_state = optimizer.update(g, opt_state, theta)
        return optax.apply_updates(theta, updates), new_state, loss, optax.tree.norm(g), aux

    return update


def _mjx_entry(step, loss, gnorm, aux, theta, wall):
    return {"step": step, "loss": float(loss), "grad_norm": None if gnorm is None else float(gnorm),
            "xi_rmse_m": [float(math.sqrt(v)) for v in np.asarray(aux["xi_mse"])],
            "final_xi_err_m": [float(v) for v in np.asarray(aux["final_xi_err"])],
            "fallen": [bool(v) for v in np.asarray(aux["fallen"])], **mjx_export_params(theta),
            "theta": {k: float(v) for k, v in theta.items()}, "wall_s": wall}


def tune_mjx(objective: MjxObjective, theta0=None, steps: int = 5, lr: float = 0.05, progress: bool = True,
             value_and_grad=None):
    """The optax loop (:func:`dcmjax.optim.make_optimizer`) on the MJX objective, forward-mode gradients.
    Log conventions as :func:`tune` (one entry per step at its start, plus a final entry;
    the returned theta has the lowest logged loss)."""
    dtype = objective.dtype
    theta = theta0 if theta0 is not None else mjx_from_params()
    theta = {k: jnp.asarray(v, dtype) for k, v in theta.items()}
    vg = value_and_grad if value_and_grad is not None else mjx_value_and_jacfwd(objective)
    from .optim import make_optimizer, optax_loop

    opt = make_optimizer(lr)

    def final_entry(th):
        loss, _, aux = vg(th)
        return _mjx_entry(steps, loss, None, aux, th, 0.0)

    return optax_loop(make_update_mjx(objective, opt, vg), theta, opt.init(theta), steps, _mjx_entry, final_entry,
                      "tune-mjx", ("k_xi", "kd"), progress)


def save_result_mjx(path: str, theta, log, config: dict) -> dict:
    """Write {"params": {k_xi, kd[, kp]}, "log": [...], "config": {...}}."""
    from .tune import _save

    return _save(path, mjx_export_params(theta), log, config)
