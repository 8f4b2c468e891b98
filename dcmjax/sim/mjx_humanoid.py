"""Full-body MJX simulation of any :class:`dcmjax.robots.Robot` **standing** under pushes.

One robot, written once in JAX over ``mjx.Data``; batch it with ``jax.vmap`` (over
``HumanoidParams``, e.g. the push impulse and direction).

Controller (every physics step; it reads the kinematics of the last forward pass, i.e.
of the state one physics step old, as a real robot reads its last sample):

1. joint PD to the keyframe: tau = kp (q_ref - q) - kd q_dot on the leg joints, the
   robot's hold gains on the others (:mod:`dcmjax.wbc.posture`), plus ``qfrc_bias``;
2. stance-weight feed-forward: - J_c^T F_c per foot, F_c = (0, 0, w_c m g) applied at that
   foot's desired CoP p_c (J_c: translational Jacobian of the point p_c fixed to the sole);
3. ankle strategy: the DCM xi = x + b x_dot, b = sqrt(z_com / g) and the tracking law
   ``dcmjax.tracking_vrp(xi, xi_ref, vrp_ref, k_xi, b)`` with xi_ref = vrp_ref = the
   standing point (midpoint of the soles at CoM height) command a CoP, projected onto the
   hull of both soles; the weight split w_l = s, w_r = 1 - s comes from the CoP's place
   between the sole centres, and the remainder r moves each foot's own CoP to c_c + r,
   which puts the moment r x F_c on the ankles.

Pushes act as a world-frame horizontal force on the root body. Falls
(:func:`dcmjax.wbc.kinematics.fall_detected`): root low, torso tilted, a floor contact
off the feet, or a non-finite state; a fallen robot freezes (its last finite state), so a
NaN in one robot of a batch never reaches the others. Walking: :mod:`.mjx_walk_tsc`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import polygon
from ..control import tracking_vrp
from ..robots import Robot, load_robot
from ..robots.model import REFERENCE_MASS
from ..wbc import kinematics as kin
from ..wbc import posture
from ..wbc.ground_force import split_cop
from .common import Push, evaluate_in_chunks
from .mjx_walk_tsc import standing_data


class HumanoidParams(NamedTuple):
    """Controller, push and fall parameters, all traced leaves (vmap over any of them).

    kp [N m/rad], kd [N m s/rad]: joint PD gains. k_xi: DCM gain [1/s] (scalar).
    push: the push on the root body (direction [rad], impulse [N s], start [s], duration [s]).
    pelvis_min: root height (world z) below which the robot has fallen [m].
    tilt_max: torso tilt above which it has fallen [rad].
    xi_tol: final horizontal DCM error that counts as recovered [m].
    """

    kp: float = 800.0
    kd: float = 30.0
    k_xi: float = 3.0
    push: Push = Push(0.0, 0.0, 0.5, 0.1)
    pelvis_min: float = 0.6
    tilt_max: float = 0.8
    xi_tol: float = 0.05


def standing_params(robot: Robot, **kw) -> HumanoidParams:
    """:class:`HumanoidParams` for ``robot``: the joint gains scaled by its mass (the
    defaults are the 76 kg TORO-like humanoid's), its fall thresholds; ``kw`` override."""
    r = robot.mass / REFERENCE_MASS
    base = dict(kp=HumanoidParams().kp * r, kd=HumanoidParams().kd * r,
                pelvis_min=robot.defaults["fall_root_height"], tilt_max=robot.defaults["fall_tilt"])
    return HumanoidParams(**{**base, **kw})


class Balance(NamedTuple):
    """Controller diagnostics of one tick (all world frame, [m] / [m/s])."""

    com: jnp.ndarray  # (3,)
    com_vel: jnp.ndarray  # (3,)
    xi: jnp.ndarray  # (3,)
    ref: jnp.ndarray  # (3,) standing point: feet midpoint at CoM height
    cop: jnp.ndarray  # (2,) commanded CoP after projection onto the support polygon


def controller(robot: Robot, params: HumanoidParams, d):
    """Joint torques (nu,) [N m] (clipped to the motor limits) and :class:`Balance`."""
    from mujoco import mjx

    dtype = d.qpos.dtype
    kp, kd = posture.hold_gains(robot, params.kp, params.kd)
    tau = posture.posture_torque(robot, d, kp, kd) + d.qfrc_bias[robot.vadr]
    com, com_vel = kin.com_state(robot, d)
    b = jnp.sqrt(jnp.maximum(com[2] - robot.ground, 1e-3) / robot.g)
    xi = com + b * com_vel
    pts, rots = kin.sole_frames(robot, d)  # (2, 3)
    ref = jnp.concatenate([0.5 * (pts[0, :2] + pts[1, :2]), com[2:]])
    vrp = tracking_vrp(xi, ref, ref, params.k_xi, b)
    support = polygon.hull_of_points(kin.sole_corners(robot, pts, rots).reshape(8, 2))
    cop, _ = polygon.project(support, vrp[:2])
    w_l, w_r, r = split_cop(cop, pts[0, :2], pts[1, :2])
    for c, w in enumerate((w_l, w_r)):  # each foot carries w_c m g at its own CoP c_c + r
        point = pts[c] + jnp.concatenate([r, jnp.zeros(1, dtype)])
        jacp, _ = mjx.jac(robot.mx, d, point, robot.sole_bodies[c])
        tau = tau - jacp[robot.vadr, 2] * (w * robot.mass * robot.g)
    tau = jnp.clip(tau, jnp.asarray(robot.ctrl_lo, dtype), jnp.asarray(robot.ctrl_hi, dtype))
    return tau, Balance(com, com_vel, xi, ref, cop)


class HumanoidResult(NamedTuple):
    """Outcome of one rollout.

    fallen: bool. t_fall: time of the fall [s] (inf if none). recovered: not fallen and
    the final DCM error below ``xi_tol``. max_com_error, max_xi_error: largest
    horizontal distance of the CoM / DCM from the standing point before any fall [m].
    final_xi_error [m] (inf if fallen). pelvis_height: final pelvis height [m].
    trace: per-step (t, com, xi, cop) when ``record=True``, else None.
    """

    fallen: jnp.ndarray
    t_fall: jnp.ndarray
    recovered: jnp.ndarray
    max_com_error: jnp.ndarray
    max_xi_error: jnp.ndarray
    final_xi_error: jnp.ndarray
    pelvis_height: jnp.ndarray
    trace: object


def rollout(robot, params: HumanoidParams, n_steps: int, d0=None, record: bool = False):
    """Simulate one standing robot for ``n_steps`` physics steps (its timestep each).

    robot: a :class:`Robot` (or a robot name / file). params: traced (see
    :func:`standing_params`). d0: initial ``mjx.Data`` (default: the keyframe). ``n_steps`` and ``record``
    are static. Control runs at every physics step. Returns ``(HumanoidResult, final Data)``.
    """
    from mujoco import mjx

    h = load_robot(robot)
    d0 = standing_data(h) if d0 is None else d0
    dtype = d0.qpos.dtype
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), params)
    inf = jnp.asarray(jnp.inf, dtype)
    zero = jnp.asarray(0.0, dtype)

    def body(carry, _):
        d, fallen, t_fall, max_com, max_xi, _ = carry
        tau, bal = controller(h, params, d)
        xfrc = kin.push_wrench(h, params.push, d.time, d.xfrc_applied.shape[0], dtype)
        d_next = mjx.step(h.mx, d.replace(ctrl=tau, xfrc_applied=xfrc))
        falls = kin.fall_detected(h, d_next, params.pelvis_min, params.tilt_max)
        freeze = fallen | falls
        d_new = jax.tree_util.tree_map(lambda a, o: jnp.where(freeze, o, a), d_next, d)
        t_new = jnp.where(falls & ~fallen, d_next.time, t_fall)
        com_err = jnp.linalg.norm(bal.com[:2] - bal.ref[:2])
        xi_err = jnp.linalg.norm(bal.xi[:2] - bal.ref[:2])
        max_com = jnp.where(fallen, max_com, jnp.maximum(max_com, jnp.where(jnp.isfinite(com_err), com_err, inf)))
        max_xi = jnp.where(fallen, max_xi, jnp.maximum(max_xi, jnp.where(jnp.isfinite(xi_err), xi_err, inf)))
        rec = (d.time, bal.com, bal.xi, bal.cop) if record else None
        return (d_new, freeze, t_new, max_com, max_xi, xi_err), rec

    carry0 = (d0, jnp.asarray(False), inf, zero, zero, zero)
    (d, fallen, t_fall, max_com, max_xi, last_xi), trace = jax.lax.scan(body, carry0, None, length=n_steps)
    final_xi = jnp.where(fallen | ~jnp.isfinite(last_xi), inf, last_xi)
    recovered = (~fallen) & (final_xi < params.xi_tol)
    res = HumanoidResult(fallen, t_fall, recovered, max_com, max_xi, final_xi, d.xpos[h.root, 2], trace)
    return res, d


_RUNNERS: dict = {}


def batched_rollout(robot, n_steps: int, record: bool = False):
    """``jit(vmap(rollout))`` over a batch of :class:`HumanoidParams` (every leaf (B,)).

    Returns ``f(params) -> HumanoidResult`` (leaves (B,)); the standing start state is
    built once and shared by the batch. Leaves are cast to the simulation's float dtype
    before the call, and the compiled function is cached per (humanoid, n_steps,
    record), so every caller with the same batch size shares one compilation.
    """
    h = load_robot(robot)
    key = (id(h), int(n_steps), bool(record))
    if key not in _RUNNERS:
        def run(params):
            d0 = standing_data(h)
            return jax.vmap(lambda p: rollout(h, p, n_steps, d0, record)[0])(params)

        jitted = jax.jit(run)
        dtype = jnp.result_type(float)

        def call(params):
            return jitted(jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), params))

        _RUNNERS[key] = (h, call)  # keeps h alive, so its id stays unique
    return _RUNNERS[key][1]


def stack_params(params_list) -> HumanoidParams:
    """Stack a list of :class:`HumanoidParams` into one with (B,) leaves."""
    return jax.tree_util.tree_map(lambda *a: jnp.stack([jnp.asarray(x) for x in a]), *params_list)


class MjxSweepBackend:
    """Evaluates batches of push cells on the full-body MJX robot **standing** (for
    :mod:`dcmjax.sweep`; same protocol as :class:`dcmjax.sim.lip.LipSweepBackend`).

    Double support, ankle strategy only: ``stepping`` is ignored and
    ``max_footstep_change`` is always 0. The push acts at ``push_start`` s for ``duration``
    s; each rollout runs ``settle`` s past the push start (plus the ``push_start`` s before
    it). ``t_fall`` is relative to the push start. Batches are padded to ``chunk`` so one
    compiled function serves them all. ``robot``: a :class:`Robot` or a robot name / file.
    """

    def __init__(self, params: HumanoidParams | None = None, duration: float = 0.1, settle: float = 3.0,
                 chunk: int = 1024, push_start: float = 0.2, robot="toro"):
        if not duration > 0:
            raise ValueError(f"duration: must be > 0, got {duration}")
        if not settle > duration:
            raise ValueError(f"settle: must exceed the push duration {duration}, got {settle}")
        self.h = load_robot(robot)
        self.params = params if params is not None else standing_params(self.h)
        self.push_start, self.duration, self.chunk = float(push_start), float(duration), int(chunk)
        dt = float(self.h.mj.opt.timestep)
        self.n_steps = int(round((push_start + settle) / dt))
        self._run = batched_rollout(self.h, self.n_steps)

    @classmethod
    def from_args(cls, a, robot=None) -> "MjxSweepBackend":
        """From the argparse namespace of ``experiments/fig5_polar_sweep.py`` (uses robot,
        push_duration, settle, chunk, and k_xi when present)."""
        robot = load_robot(robot if robot is not None else a.robot)
        kw = {"k_xi": float(a.k_xi)} if getattr(a, "k_xi", None) is not None else {}
        return cls(standing_params(robot, **kw), duration=a.push_duration, settle=a.settle, chunk=a.chunk,
                   robot=robot)

    def _batch(self, directions, impulses) -> HumanoidParams:
        n = len(directions)
        full = lambda v: jnp.full((n,), v)
        push = Push(jnp.asarray(directions), jnp.asarray(impulses), full(self.push_start), full(self.duration))
        return jax.tree_util.tree_map(full, self.params._replace(push=Push()))._replace(push=push)

    def evaluate(self, stepping, directions, impulses) -> dict:
        """stepping, directions [rad], impulses [N s]: (B,). Returns numpy (B,) arrays
        recovered, t_fall [s after the push start; inf if none], max_xi_error [m],
        max_footstep_change [m] (always 0: the robot does not step)."""
        def run_chunk(di, im, k):
            r = self._run(self._batch(di, im))
            return {"recovered": np.asarray(r.recovered)[:k], "t_fall": np.asarray(r.t_fall)[:k] - self.push_start,
                    "max_xi_error": np.asarray(r.max_xi_error)[:k], "max_footstep_change": np.zeros(k)}

        return evaluate_in_chunks(run_chunk, (directions, impulses), self.chunk, lambda k: self.chunk)
