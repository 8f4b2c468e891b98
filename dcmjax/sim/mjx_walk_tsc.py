"""Any MJX humanoid (:class:`dcmjax.robots.Robot`) walking on the DCM generator with a
torque-level task-space controller (closed form, no QP, no IK).

Controller, every physics step (reads the kinematics of the last forward pass), built
from the tasks of :mod:`dcmjax.wbc`:

1. **estimate**: xi = x + b v, x = whole-body CoM, v = ``vel_mix`` * root (free-joint)
   velocity + (1 - ``vel_mix``) * CoM velocity; optionally seen ``xi_delay`` s late, and
   then optionally predicted forward over the CoPs applied since (:func:`predict_dcm`);
2. **generator**: ``dcmjax.generator.tick`` -> commanded VRP and the adjusted footsteps;
   the stepping law judges the DCM of its own velocity mix ``step_vel_mix`` (default
   ``vel_mix``'s; the G1's robot file sets 0, see the README for why);
   the VRP projected on the real support polygon (the stance sole in single support, the
   hull of both soles otherwise; soles measured) -> CoP p;
3. **ground force** (:func:`dcmjax.wbc.ground_force.ground_force`): F = m (a_xy, g + a_z),
   a_xy = (x - p) / b^2, F_z >= 0, F_xy in the friction cone ``mu``;
4. **distribution**: single support: all on the stance foot at p; walking double
   support: the landing foot's share ramps s = t / T_DS; start / stop: from the CoP's
   place between the soles; each foot's CoP c_f + r, clipped to its sole;
5. **stance legs**: tau = -J_p(p_f)^T (w_f F) - J_r^T (w_f M), with M the root's
   orientation moment (:mod:`dcmjax.wbc.torso`), clipped so each foot's effective CoP
   stays on its sole shrunk by ``sole_scale``; a joint on both legs' chains gets both
   feet's terms;
6. **swing leg**: J_p^T (Kp e + Kd e_dot) + J_r^T (K_o e_o - D_o omega) to a min-jerk
   path from the lift-off point to the generator's adjusted footstep, reached at
   ``sw_frac`` T_SS, height ``lift``; after touchdown the swing PD fades out over
   ``t_blend`` while the foot takes load; with step-timing adaptation (``timed``) the
   path follows the re-timed touchdown (:func:`_swing_progress`);
7. **posture**: + qfrc_bias (gravity and Coriolis compensation of every joint) + joint
   PD to the keyframe (weak on the legs, the robot's hold gains elsewhere); clipped to
   the motor limits.

Falls (:func:`dcmjax.wbc.kinematics.fall_detected`): root low, torso tilted, a floor
contact off the feet, or a non-finite state; a fallen robot freezes (its last finite
state), so one fall never reaches the rest of a batch.

Measured on the TORO-like humanoid (``toro``; 2 ms steps, 0.15 m steps, 0.5/0.1 s,
``python -m experiments.walk_quality``): 20 steps, no fall, DCM error RMS 1.44 / max
2.92 cm, stance slip max 3.5 mm, landings within 3.6 mm; 0.7/0.2 s: RMS 1.14 cm. What
mattered in its tuning: ``vel_mix`` = 0.5 (pelvis-only velocity gives a periodic +-3.5 cm
error, CoM-only falls), the swing reaching its target at 0.85 T_SS (``sw_frac``; 1.0
lands late and slides), and ``moment_clip`` (without it the root moment tips the stance
foot onto its edge on 0.20 m steps). The force and moment gains default to TORO's scaled
by the robot's mass (``dcmjax.robots.derived_defaults``); a robot file may set them.

API: ``walk_setup(robot, n_steps, ...) -> (d0, footsteps, TscParams)``, ``rollout(robot,
params, footsteps, n_ticks, d0, record)`` (jittable, every parameter traced; batch it with
``jax.vmap``), ``walk_rollout(...)`` (jitted, cached), :func:`landed_footsteps`,
:func:`as_lip_result`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import polygon
from ..dcm import DOUBLE, SINGLE, phase_at, straight_walk, walk_duration
from ..gait import FootShape, Gait
from ..generator import GeneratorInputs, GeneratorParams, init_state, phase_of, tick
from ..push import StepLimits
from ..robots import Robot, load_robot
from ..wbc import ground_force as gf
from ..wbc import kinematics as kin
from ..wbc import posture, torso
from ..wbc.estimate import XI_BUFFER, estimate_dcm, predict_dcm, remix_dcm  # noqa: F401 (re-exported)
from .common import Push, SwingDisturbance, swing_reference, tie_carry
from .mjx_walk_results import TscResult, TscTrace, as_lip_result, landed_footsteps  # noqa: F401 (re-exported)
from .mjx_walk_tasks import _leg_torques, _loads, _Setup, _swing_progress, _swing_targets



class TscParams(NamedTuple):
    """Walking-controller parameters, all traced leaves. Gains marked * default to the
    robot's (``robot.defaults["controller"]``, TORO's scaled by mass); the values here
    are TORO's."""

    gen: GeneratorParams
    kz: float = 100.0  # CoM height PD [1/s^2]
    dz: float = 20.0  # [1/s]
    k_rot: float = 800.0  # * root orientation PD [N m / rad]
    d_rot: float = 80.0  # * [N m s / rad]
    kp_sw: float = 3000.0  # * swing foot position PD [N/m]
    kd_sw: float = 150.0  # * [N s/m]
    kp_swo: float = 150.0  # * swing foot orientation PD [N m/rad]
    kd_swo: float = 8.0  # *
    lift: float = 0.05  # swing apex [m]
    depth: float = 0.005  # the swing target ends this far below the ground [m]
    sw_frac: float = 0.85  # the swing reference reaches the footstep at sw_frac * T_SS
    t_blend: float = 0.03  # touchdown: swing PD fades out over this time in DS [s]
    kq: float = 5.0  # * posture PD of the leg joints to the keyframe [N m/rad]
    dq: float = 1.0  # * leg joint damping [N m s/rad]
    vel_mix: float = 0.5  # 1: DCM from the root velocity, 0: from the CoM velocity
    # the mix of the DCM that the stepping law judges (module docstring, 2.); None: vel_mix's,
    # whatever vel_mix is (tuned, swept); a robot file or the caller may set it apart
    step_vel_mix: float | None = None
    ds_time_split: float = 1.0  # 1: DS weight s = t/T_DS, 0: from the CoP position
    pelvis_min: float = 0.6  # fall: root below this height [m] (robot file: fall_root_height)
    tilt_max: float = 0.8  # fall: torso tilt above this [rad] (robot file: fall_tilt)
    moment_clip: float = 1.0  # 1: clip the root moment so each foot's effective CoP stays on its sole
    sole_scale: float = 0.8  # ... shrunk by this factor about the sole centre
    mu: float = 0.7  # * friction used by the controller: |F_xy| <= mu F_z
    # the generator sees the measured DCM this late [s] (an estimator's lag; 0: none), at most
    # (XI_BUFFER - 1) physics steps; the controller's own force law uses the current state
    xi_delay: float = 0.0
    # 1: compensate that lag: integrate eq. (1) from the delayed DCM over the CoPs applied
    # since (piecewise constant, exact for the LIP); 0: use the delayed DCM as it is
    xi_predict: float = 0.0
    push: Push = Push(0.0, 0.0, -1.0, 0.1)  # world-frame push(es) on the root (none by default)
    # offset of the swing foot's tracked path (a stumble, Fig. 6); none by default
    swing_dist: SwingDisturbance = SwingDisturbance()


def default_params(robot: Robot, t_ss=None, t_ds=None, com_height=None, stepping=1.0, stumble=0.0, k_xi=None,
                   **kw) -> TscParams:
    """The robot's defaults (gait, virtual foot, step limits, fall thresholds, gains), with
    ``kw`` overriding :class:`TscParams` fields."""
    df = robot.defaults
    gait = Gait(t_ss=df["t_ss"] if t_ss is None else t_ss, t_ds=df["t_ds"] if t_ds is None else t_ds,
                com_height=df["com_height"] if com_height is None else com_height)
    limits = StepLimits(df["max_step_x"], df["max_step_y"], df["min_step_width"], df["nominal_width"])
    gen = GeneratorParams(gait=gait, foot=FootShape.rectangle(*df["virtual_foot"]), limits=limits, stepping=stepping,
                          stumble=stumble, k_xi=jnp.asarray(np.full(3, df["k_xi"] if k_xi is None else k_xi)))
    unknown = sorted(set(kw) - set(TscParams._fields))
    if unknown:
        raise ValueError(f"{unknown[0]}: not a walking-controller parameter")
    gains = {**df["controller"], "pelvis_min": df["fall_root_height"], "tilt_max": df["fall_tilt"], **kw}
    return TscParams(gen, **gains)


def walk_footsteps(robot: Robot, n_steps: int, step_length: float, d0):
    """Straight-walk footsteps (n_steps+2, 3) from where the soles stand in ``d0``."""
    pts, _ = kin.sole_frames(robot, d0)
    pts = np.asarray(pts)
    feet = straight_walk(n_steps, step_length, width=float(pts[0, 1] - pts[1, 1]))
    feet[:, 0] += pts[:, 0].mean()
    feet[:, 1] += pts[:, 1].mean()
    return feet


def standing_data(robot: Robot):
    """``mjx.Data`` at the keyframe after one forward pass, computed by C MuJoCo
    (``mj_forward``, float64) and put on the device (``mjx.put_data``), each leaf cast to
    the dtype ``mjx.make_data`` gives it, which is what ``mjx.step`` returns (also under
    ``jax_enable_x64``, where ``put_data`` would give int32 contact indices). Not
    ``jax.jit(mjx.forward)``: compiling that took 11 s of a cold GPU sweep's set-up (13 s on
    this project's CPU), and run op by op it dispatches thousands of small operations.
    The solver fields ``mjx.step`` recomputes (contacts, constraint rows, ``qLD``) may differ
    from MJX's own forward pass; the kinematics the controller reads on the first tick agree
    to float32 rounding."""
    import mujoco
    from mujoco import mjx

    md = mujoco.MjData(robot.mj)
    md.qpos[:] = np.asarray(robot.qpos0, float)
    mujoco.mj_forward(robot.mj, md)
    like = mjx.make_data(robot.mx)
    return jax.tree_util.tree_map(lambda a, ref: jnp.asarray(a, ref.dtype), mjx.put_data(robot.mj, md), like)


def walk_setup(robot, n_steps: int, step_length: float | None = None, t_ss=None, t_ds=None, **kw):
    """``(d0, footsteps (n_steps+2, 3), TscParams)`` for a straight walk of ``robot`` (a
    :class:`Robot` or a robot name / file) from its keyframe. ``step_length``, ``t_ss``,
    ``t_ds``: default the robot's. ``kw``: overrides for :func:`default_params`."""
    robot = load_robot(robot)
    d0 = standing_data(robot)
    length = robot.defaults["step_length"] if step_length is None else step_length
    return d0, walk_footsteps(robot, n_steps, length, d0), default_params(robot, t_ss, t_ds, **kw)


class WalkProgram(NamedTuple):
    """One walking rollout cut at the physics step, so that a driver may run the tick as a
    scan (:func:`rollout`) or as separately compiled stages (:mod:`dcmjax.sim.staged`).

    ``carry0``: the state before tick 0. ``pre(carry, k) -> (carry1, d_in, aux, rec)``: the
    controller at tick ``k`` (stages 1-7 of the module docstring); ``d_in`` is the
    ``mjx.Data`` to step (torques and the push applied), ``aux`` what the bookkeeping after
    the step needs, ``rec`` the tick's :class:`TscTrace` (None without ``record``).
    ``post(carry1, d_next, aux) -> carry2``: fall detection and bookkeeping on the stepped
    state. ``finish(carry) -> TscResult``."""

    carry0: tuple
    pre: object
    post: object
    finish: object


class _Aux(NamedTuple):
    t: jnp.ndarray  # [s]
    err: jnp.ndarray  # |xi - xi_ref| (xy) [m]
    stance_mask: jnp.ndarray  # (2,) bool: the foot is not swinging
    w: jnp.ndarray  # (2,) load shares
    pts: jnp.ndarray  # (2, 3) sole points before the step [m]


def walk_program(robot: Robot, params: TscParams, footsteps, n_ticks: int, d0, record: bool = True,
                 timed: bool = False) -> WalkProgram:
    """:class:`WalkProgram` of the walk of :func:`rollout` (same arguments)."""
    dtype = d0.qpos.dtype
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), params)
    footsteps = jnp.asarray(footsteps, dtype)
    n = footsteps.shape[0] - 1
    gp, sd = params.gen, params.swing_dist
    gait = gp.gait
    dist_step = phase_at(gait, n, sd.start).step  # only the swing under way at sd.start is disturbed
    dt = jnp.asarray(robot.mj.opt.timestep, dtype)
    com0, _ = kin.com_state(robot, d0)
    pts0, _ = kin.sole_frames(robot, d0)
    kp_joint, kd_joint = posture.hold_gains(robot, params.kq, params.dq)
    s = _Setup(dt, gait.b, params.sw_frac * gait.t_ss, com0[2], jnp.mean(pts0[:, 2]),
               jnp.clip(jnp.round(params.xi_delay / dt), 0, XI_BUFFER - 1).astype(jnp.int32), kp_joint, kd_joint)
    lo, hi = jnp.asarray(robot.ctrl_lo, dtype), jnp.asarray(robot.ctrl_hi, dtype)
    inf, zero = jnp.asarray(jnp.inf, dtype), jnp.asarray(0.0, dtype)

    def pre(carry, k):
        d, gst, fallen, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, last_err, xi_buf, cop_buf, u_sw = carry
        t = k * dt
        com, com_vel, v_est, xi_now, xi, xi_buf = estimate_dcm(robot, d, k, xi_buf, cop_buf, params.vel_mix,
                                                               s.lag_steps, params.xi_predict, s.dt, s.b)
        pts, rots = kin.sole_frames(robot, d)
        ph = phase_of(gait, gst, t)
        in_ss, in_ds = ph.kind == SINGLE, ph.kind == DOUBLE
        i = jnp.clip(ph.step, 1, n - 1)
        swing_foot = (i + 1) % 2
        stance_foot = 1 - swing_foot
        new_foot = (ph.step + 1) % 2  # in a walking DS: the foot that just landed
        start_xy = liftoff[swing_foot]
        # stage 2: the generator, fed the swing error against its last footstep
        u_old = u_sw if timed else ph.local_time / s.t_sw
        r_ref_old = swing_reference(start_xy, gst.footsteps[jnp.clip(i + 1, 0, n), :2], u_old, 1.0)
        swing_err = jnp.where(in_ss, pts[swing_foot, :2] - r_ref_old, 0.0)
        # the stepping law's DCM: the same estimate with its own velocity mix (unset: the same)
        xi_step = xi if params.step_vel_mix is None else remix_dcm(robot, d, xi, com_vel, params.vel_mix,
                                                                   params.step_vel_mix, s.b)
        gst, out = tick(gp, gst, GeneratorInputs(t, xi, swing_err, xi_step))
        u3, u_sw = _swing_progress(params, s, gait, gst, ph, i, u_sw, timed)
        corners = kin.sole_corners(robot, pts, rots)
        st_c = corners[stance_foot]
        support = jnp.where(in_ss, jnp.concatenate([st_c, jnp.broadcast_to(st_c[-1:], st_c.shape)]),
                            polygon.hull_of_points(corners.reshape(8, 2)))
        cop, _ = polygon.project(support, out.vrp_cmd[:2])
        cop_buf = cop_buf.at[k % XI_BUFFER].set(cop)
        # stages 3-4: ground force and its distribution
        force = gf.ground_force(com, v_est[2], cop, s.z0, s.b, robot.mass, robot.g, params.kz, params.dz, params.mu)
        w, cops = _loads(params, gait, ph, cop, pts, corners, stance_foot, new_foot)
        moment = torso.root_moment(robot, d, params.k_rot, params.d_rot)
        # stages 5-6: stance and swing legs
        target = gst.footsteps[jnp.clip(i + 1, 0, n), :2]
        dist_on = (ph.step == dist_step) & (sd.start >= 0.0)
        p_ref, v_ref, xy_gen, z_ref, off = _swing_targets(params, s, ph, start_xy, target, t, u3, dist_on, sd)
        # landing foot in DS: the final swing target, PD fading out
        # (with eq. (27) on, the generator has already moved the footstep to where it landed)
        p_land = jnp.concatenate([target + (1.0 - gp.stumble) * off, (s.ground - params.depth)[None]])
        blend = jnp.clip(1.0 - ph.local_time / jnp.maximum(params.t_blend, 1e-6), 0.0, 1.0)
        is_swing = [in_ss & (swing_foot == c) for c in range(2)]
        is_land = [in_ds & (new_foot == c) for c in range(2)]
        tau = _leg_torques(robot, params, d, pts, rots, cops, w, force, moment, p_ref, v_ref, p_land, blend,
                           is_swing, is_land)
        # stage 7: gravity / Coriolis compensation and posture
        tau = tau + d.qfrc_bias[robot.vadr] + posture.posture_torque(robot, d, s.kp_joint, s.kd_joint)
        tau = jnp.clip(tau, lo, hi)
        xfrc = kin.push_wrench(robot, params.push, t, d.xfrc_applied.shape[0], dtype)
        err = polygon.safe_norm((xi_now - out.xi_ref)[:2])
        rec = None
        if record:
            rec = TscTrace(t, com, xi_now, out.xi_ref, out.vrp_cmd, cop, pts, jnp.concatenate([xy_gen, z_ref[None]]),
                           out.step, out.kind, w, d.xpos[robot.root], kin.torso_tilt(robot, d), tau, force, fallen,
                           com + s.b * com_vel, out.vrp_ref, out.footsteps, out.index, out.xi_error,
                           out.xi_error_ankle, out.xi_error_step, pts[jnp.where(in_ss, swing_foot, stance_foot)],
                           swing_err, d.qpos, out.ss_duration)
        carry1 = (d, gst, fallen, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, last_err, xi_buf, cop_buf,
                  u_sw)
        aux = _Aux(t, err, jnp.stack([~is_swing[0], ~is_swing[1]]), w, pts)
        return carry1, d.replace(ctrl=tau, xfrc_applied=xfrc), aux, rec

    def post(carry1, d_next, aux):
        d, gst, fallen, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, _, xi_buf, cop_buf, u_sw = carry1
        falls = kin.fall_detected(robot, d_next, params.pelvis_min, params.tilt_max)
        freeze = fallen | falls
        d_new = jax.tree_util.tree_map(lambda a_, o: jnp.where(freeze, o, a_), d_next, d)
        t_fall = jnp.where(falls & ~fallen, aux.t + dt, t_fall)
        # bookkeeping: DCM error, slip of loaded feet (w > 0.3: a foot lands moving a little)
        ok = ~fallen
        se2 = se2 + jnp.where(ok, aux.err**2, 0.0)
        emax = jnp.where(ok, jnp.maximum(emax, aux.err), emax)
        cnt = cnt + ok.astype(dtype)
        new_pts = kin.sole_frames(robot, d_next)[0][:, :2]
        loaded = aux.stance_mask & (aux.w > 0.3)
        moved = jnp.sqrt(jnp.sum((new_pts - aux.pts[:, :2]) ** 2, axis=1) + 1e-30)
        slip = slip + jnp.where(ok, jnp.sum(jnp.where(loaded, moved, 0.0)), 0.0)
        anchor = jnp.where(loaded[:, None], anchor, new_pts)
        disp = jnp.sqrt(jnp.sum((new_pts - anchor) ** 2, axis=1) + 1e-30)
        slip_max = jnp.where(ok, jnp.maximum(slip_max, jnp.max(jnp.where(loaded, disp, 0.0))), slip_max)
        liftoff = jnp.where(aux.stance_mask[:, None], new_pts, liftoff)
        return (d_new, gst, freeze, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, aux.err, xi_buf,
                cop_buf, u_sw)

    def finish(carry):
        d, gst, fallen, t_fall, se2, emax, cnt, slip, _, slip_max, _, last_err, _, _, _ = carry
        ph = phase_of(gait, gst, jnp.minimum(t_fall, n_ticks * dt))
        ss_change = gst.ss_change if timed else jnp.zeros(n + 1, dtype)
        return TscResult(fallen, t_fall, jnp.sqrt(se2 / jnp.maximum(cnt, 1.0)), emax, slip, slip_max, ph.step,
                         gst.footsteps, jnp.where(fallen, inf, last_err), cnt, ss_change)

    f0 = pts0[:, :2]
    carry0 = (d0, init_state(footsteps, timing=timed), jnp.asarray(False), inf, zero, zero, zero, zero, f0, zero, f0,
              zero, jnp.zeros((XI_BUFFER, 3), dtype), jnp.zeros((XI_BUFFER, 2), dtype), zero)
    return WalkProgram(tie_carry(carry0, params, footsteps), pre, post, finish)


def rollout(robot: Robot, params: TscParams, footsteps, n_ticks: int, d0, record: bool = True, timed: bool = False):
    """Walk ``footsteps`` (n+1, 3) for ``n_ticks`` physics steps from ``d0``; returns
    ``(TscResult, TscTrace or None)``. One robot; every parameter traced; ``n_ticks``,
    ``record`` and ``timed`` static. ``timed``: the generator state carries the step
    durations, so ``params.gen.timing`` > 0 re-times them (step-timing adaptation,
    :mod:`dcmjax.timing`); the phase, the load split and the swing path then follow the
    re-timed walk. Without it, the paper's walk exactly. A scan of :func:`walk_program`'s
    tick around ``mjx.step``."""
    from mujoco import mjx

    prog = walk_program(robot, params, footsteps, n_ticks, d0, record, timed)

    def body(carry, k):
        carry1, d_in, aux, rec = prog.pre(carry, k)
        return prog.post(carry1, mjx.step(robot.mx, d_in), aux), rec

    carry, trace = jax.lax.scan(body, prog.carry0, jnp.arange(n_ticks))
    return prog.finish(carry), trace


_CACHE: dict = {}


def walk_rollout(n_steps_sim: int, n_walk_steps: int = 6, step_length: float | None = None,
                 params: TscParams | None = None, t_ss=None, t_ds=None, robot="toro", record: bool = True,
                 timed: bool = False, **kw):
    """Walk ``n_walk_steps`` steps (+ a closing step) for ``n_steps_sim`` physics steps, jitted
    and cached per (robot, length, record, timed). Returns ``(TscResult, TscTrace or None,
    footsteps)``; ``kw`` overrides :class:`TscParams` fields; ``timed``: see :func:`rollout`."""
    robot = load_robot(robot)
    d0, feet, p = walk_setup(robot, n_walk_steps, step_length, t_ss, t_ds, **kw)
    params = p if params is None else params
    key = (id(robot), int(n_steps_sim), feet.shape, bool(record), bool(timed))
    if key not in _CACHE:
        _CACHE[key] = (robot, jax.jit(lambda p_, fs, d: rollout(robot, p_, fs, n_steps_sim, d, record, timed)))
    res, tr = _CACHE[key][1](params, feet, d0)
    return res, tr, feet


def walk_ticks(robot: Robot, gait: Gait, n_walk_steps: int, extra: float = 1.0) -> int:
    """Physics steps of a walk of ``n_walk_steps`` (+ closing step) and ``extra`` s standing."""
    return int(round((float(walk_duration(gait, n_walk_steps + 3)) + extra) / float(robot.mj.opt.timestep)))
