"""The walking controller's per-tick tasks (:mod:`dcmjax.sim.mjx_walk_tsc`, stages 4-6 of
its docstring): load shares, swing progress and reference, the legs' torques."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..dcm import DOUBLE, SINGLE
from ..generator import ss_durations
from ..wbc import ground_force as gf
from ..wbc import kinematics as kin
from ..wbc import swing, torso
from .common import swing_reference


class _Setup(NamedTuple):
    """Per-rollout constants derived once from the robot and d0."""

    dt: jnp.ndarray
    b: jnp.ndarray
    t_sw: jnp.ndarray
    z0: jnp.ndarray
    ground: jnp.ndarray
    lag_steps: jnp.ndarray
    kp_joint: jnp.ndarray  # (nu,)
    kd_joint: jnp.ndarray


def _loads(params, gait, ph, cop, pts, corners, stance_foot, new_foot):
    """Stage 4: load shares w (2,) and each foot's CoP (2, 2)."""
    in_ss, in_ds = ph.kind == SINGLE, ph.kind == DOUBLE
    w_l_cop, _, _ = gf.split_cop(cop, pts[0, :2], pts[1, :2])
    s = jnp.clip(ph.local_time / gait.t_ds, 0.0, 1.0)
    w_l_time = jnp.where(new_foot == 0, s, 1.0 - s)
    w_l_ds = params.ds_time_split * w_l_time + (1.0 - params.ds_time_split) * w_l_cop
    w_l = jnp.where(in_ss, (stance_foot == 0).astype(cop.dtype), jnp.where(in_ds, w_l_ds, w_l_cop))
    w = jnp.stack([w_l, 1.0 - w_l])
    cops = gf.foot_cops(cop, w, pts[:, :2], corners)
    return w, jnp.where(in_ss, jnp.broadcast_to(cop, (2, 2)), cops)


def _swing_progress(params, s: _Setup, gait, gst, ph, i, u_sw, timed: bool):
    """Swing progress u in [0, 1] this tick and the next (for the reference velocity): a
    pair ``(u, u_xy1, u_z1)`` and the progress carried to the next tick. Planned timing:
    u = t_loc / t_sw, t_sw = ``sw_frac`` T_SS. Re-timed (``timed``): u is carried and
    advanced by du = dt (1 - u) / (t_sw - t_loc) with t_sw = ``sw_frac`` times the step's
    current single support, which is t_loc / t_sw exactly while the timing holds and, when
    a re-timing moves the touchdown, bends the path continuously towards the new time
    instead of jumping along it."""
    if not timed:
        u = ph.local_time / s.t_sw
        return (u, (ph.local_time + s.dt) / s.t_sw, u + s.dt / s.t_sw), u_sw
    t_sw = params.sw_frac * ss_durations(gait, gst)[i]
    rem = jnp.maximum(t_sw - ph.local_time, s.dt)
    u_next = jnp.where(ph.kind == SINGLE, jnp.minimum(u_sw + s.dt * (1.0 - u_sw) / rem, 1.0), 0.0)
    return (u_sw, u_next, u_next), u_next


def _swing_targets(params, s: _Setup, ph, start_xy, target, t, u3, dist_on, sd):
    """Stage 6 reference at swing progress ``u3`` (:func:`_swing_progress`): swing-foot
    position and velocity (3,) (with any stumble offset), the generator's undisturbed
    r_ref (2,), the swing height, the stumble offset."""
    in_ss = ph.kind == SINGLE
    dt = s.dt
    u, u_xy1, u_z1 = u3
    xy_gen = swing_reference(start_xy, target, u, 1.0)
    off = jnp.where(dist_on, sd.displacement(t), 0.0)
    off1 = jnp.where(dist_on & in_ss, sd.displacement(t + dt), 0.0)
    xy_ref = xy_gen + jnp.where(in_ss, off, 0.0)
    xy_ref1 = swing_reference(start_xy, target, u_xy1, 1.0) + off1
    z_ref = swing.swing_height(u, s.ground, params.lift, params.depth)
    z_ref1 = swing.swing_height(u_z1, s.ground, params.lift, params.depth)
    p_ref = jnp.concatenate([xy_ref, z_ref[None]])
    v_ref = (jnp.concatenate([xy_ref1, z_ref1[None]]) - p_ref) / dt
    return p_ref, v_ref, xy_gen, z_ref, off


def _leg_torques(robot, params, d, pts, rots, cops, w, force, moment, p_ref, v_ref, p_land, blend, is_swing, is_land):
    """Stages 5 and 6: stance and swing torques (nu,) of both legs."""
    from mujoco import mjx

    vadr = np.asarray(robot.vadr)
    own = [jnp.asarray(np.logical_xor(m, robot.leg_mask[1 - c]) & m) for c, m in enumerate(robot.leg_mask)]
    small = kin.sole_corners(robot, pts, rots, params.sole_scale)
    tau = jnp.zeros(len(vadr), pts.dtype)
    for c in range(2):
        jp_full, jr_full = mjx.jac(robot.mx, d, pts[c], robot.sole_bodies[c])  # (nv, 3) each
        jp, jr = jp_full[vadr], jr_full[vadr]  # zero off this leg's chain
        point = jnp.concatenate([cops[c], pts[c, 2:]])
        jp_cop = gf.point_jacobian(jp, jr, point, pts[c])
        m_clip = torso.clip_moment_to_sole(moment, cops[c], force[2], small[c])
        m_c = params.moment_clip * m_clip + (1.0 - params.moment_clip) * moment
        tau_sup = gf.stance_torque(jp_cop, jr, w[c], force, m_c)
        v_foot, om_foot = jp_full.T @ d.qvel, jr_full.T @ d.qvel
        rot0 = jnp.asarray(robot.sole_rot0[c], pts.dtype)
        m_sw = params.kp_swo * torso.vee_error(rots[c] @ rot0.T) - params.kd_swo * om_foot
        f_sw = params.kp_sw * (p_ref - pts[c]) + params.kd_sw * (v_ref - v_foot)
        f_land = params.kp_sw * (p_land - pts[c]) - params.kd_sw * v_foot
        tau_sw = own[c] * swing.foot_task_torque(jp, jr, f_sw, m_sw)
        tau_land = own[c] * swing.foot_task_torque(jp, jr, f_land, m_sw)
        tau = tau + jnp.where(is_swing[c], tau_sw, tau_sup + jnp.where(is_land[c], blend, 0.0) * tau_land)
    return tau
