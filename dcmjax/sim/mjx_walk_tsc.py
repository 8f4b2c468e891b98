"""Full-body MJX humanoid walking on the DCM generator with a torque-level task-space
controller (closed form, no QP, no IK).

STATE (batch 1, CPU, jit(lax.scan), 2 ms steps; numbers from ``python -m
dcmjax.sim.mjx_walk_tsc``; measured DCM = the controller's estimate, "CoM-DCM" = x + b
x_dot with the true whole-body CoM velocity; both vs the generator's xi_ref, walking
phases only, i.e. after the 1 s start phase):

* **It walks.** 0.15 m steps, T_SS/T_DS = 0.5/0.1 s, default parameters (stepping on,
  stumble input off): **20 steps** + closing step + 1 s standing (14.6 s, the full
  walk): no fall; measured-DCM error RMS 1.44 cm / max 2.92 cm (max at the start of the
  2nd single support, x lag); CoM-DCM error RMS 0.91 / max 1.36 cm; stance-foot slip:
  2.6 mm net per stance in steady state (max 3.5 mm), 10.7 cm total path over the walk
  (mostly sub-mm jitter summed over 7300 ticks); landings within 3.1 mm (x) / 2.3 mm (y)
  of the planned footsteps; the stepping strategy moves footsteps by only ~4 mm; no
  torque saturation (max 48 % of the limit, hip pitch); torso tilt < 0.075 rad; CoM
  height 0.909-0.915 m. 6 steps: no fall, RMS 1.30 / max 2.92 cm (CoM-DCM 0.82 / 1.36
  cm), slip max 3.5 mm. Compile ~30 s, 14.6 s simulated in ~40-70 s on 2 shared cores.
* with the generator's stumble input on (``--stumble 1``), 6 steps: no fall, RMS 1.19 /
  max 2.70 cm (CoM-DCM 0.79 / 1.39), slip max 3.6 mm. T_SS/T_DS = 0.7/0.2 s, 20 steps
  (``python -m experiments.walk_quality``): no fall, RMS 1.14 / max 1.98 cm (CoM-DCM 0.99 /
  1.56), slip max 2.0 mm.
* stumbles (``swing_dist``; ``experiments.fig6_stumble --backend mjx``, 0.7/0.2 s, stepping
  off): with eqs. (27)/(28) every touchdown error up to 30 cm recovers, without them the
  walk falls from 14 cm on; two 30 N s backward pushes (``experiments.fig4_two_pushes
  --backend mjx``): recovered.
* 0.20 m steps, 6 steps: no fall (RMS 1.65 / max 3.83 cm; the stepping strategy
  shortens the 2nd step by 5 cm, then ~0.19-0.20 m). 0.25 m planned: the generator's
  kinematic limit (max_dx 0.20) clips every step to 0.20 m; walks, no fall. Before
  ``moment_clip`` (= 0) both fell (t = 4.7 s / 3.4 s): in the 2nd single support the
  pelvis-upright moment M, which reaches the ground as a pure moment, pushed the
  effective CoP off the stance sole; the stance foot rolled onto its edge, lifted
  (z up to 5-7 cm) and slid. ``moment_clip`` = 1 limits M_x, M_y so each foot's CoP
  shift (-M_y, M_x)/F_z stays on the sole shrunk to 80 %.
* what mattered: (a) the DCM velocity estimate: ``vel_mix`` = 0.5 (mean of pelvis and
  whole-body CoM velocity). Pelvis only (1.0) walks too, but with a periodic +-3.5 cm
  x-error (the swing leg's reaction pushes the pelvis back then forward) and the
  stepping strategy lengthens every step by ~2 cm (RMS 1.85 cm); CoM only (0.0) falls
  at 3.27 s: in the 2nd single support the commanded CoP saturates at the outer sole
  edge, the stance foot rolls/lifts and slides (stance foot z up to 5 cm), the robot
  topples. (b) the swing reference finishing at 0.85 T_SS (``sw_frac``): with 1.0
  the foot lagged 1-1.5 cm in z and landed during the DS, sliding ~1.4 cm per landing;
  with 0.85 and Kp/Kd 3000/150 the slip dropped to < 5 mm.
* pushes on the pelvis during walking (0.1 s at t = 2.3 s, i.e. early in the 3rd single
  support, right stance; 6-step walk): forward 15 N s: no fall (DCM max 6.8 cm, one
  footstep +5 cm). Forward 30 N s: falls at 3.13 s with the defaults (torso tilt > 0.8
  rad: the upright moment is capped by ``moment_clip``/k_rot = 800 and the footstep
  adjustment saturates at max_dx); survives with ``k_rot=2500 d_rot=200`` (four
  steps lengthened by 5 cm each, the max_dx limit; slip max 2.3 cm). Lateral (+y)
  30 N s: falls at 3.11 s (torso tilt) with either k_rot; the swing foot is moved out
  by the max_dy = 0.15 m limit. Lateral 15 N s ran only with ``moment_clip`` = 0:
  survived, slip max 9.4 cm. k_rot = 2500 on the 20-step walk: no fall, RMS 1.44 cm
  (CoM-DCM 0.85) but twice the slip jitter (path 20.8 cm, max 6.2 mm), so not default.
* not done: turning, uneven ground, a contact-wrench-aware distribution (QP) or a
  centroidal-momentum torso law, which the push failures point to. (Batches: the sweep
  and the tests ``vmap`` this rollout; all parameters are traced leaves.)

Controller, every 2 ms physics step (reads the kinematics of the last forward pass):

1. measured DCM xi = x + b v, x = whole-body CoM (``subtree_com``), v = ``vel_mix`` *
   pelvis (free-joint) velocity + (1 - ``vel_mix``) * whole-body CoM velocity;
2. ``dcmjax.generator.tick`` -> commanded VRP (and the adjusted footsteps); the
   commanded VRP projected on the real support polygon (stance sole in SS, hull of
   both soles otherwise; soles from the measured foot sites) -> CoP p;
3. total ground force F = m (a_xy, g + a_z), a_xy = (x - p) / b^2 (the LIP law: the
   force through the CoP points from the CoP to the CoM), a_z = kz (z0 - z) - dz v_z;
   F_z >= 0 and F_xy scaled into the friction cone |F_xy| <= ``mu`` F_z;
4. distribution: SS: all on the stance foot at p. Walking DS: the landing foot gets
   s = t / T_DS, the other 1 - s; each foot's CoP is c_f + r with the common r that
   makes the combined CoP equal to p, clipped to its sole. Start / stop: s from the
   CoP's position between the sole centres (:func:`.mjx_humanoid.split_cop`);
5. support leg f (weight w_f): tau = qfrc_bias(leg) - J_p(p_f)^T (w_f F) - J_r^T (w_f M),
   J_p: translational Jacobian at the foot's CoP point, J_r: the foot's rotational
   Jacobian (leg columns). -J_r^T M puts the pure moment M on the pelvis (foot fixed):
   M = K_R e_R - D_R omega_pelvis holds the pelvis upright with zero yaw; M reaches the
   ground too and shifts that foot's CoP by (-M_y, M_x)/F_z, so M_x, M_y are clipped to
   keep the shifted CoP on the sole shrunk by ``sole_scale`` (``moment_clip``);
6. swing leg: tau = qfrc_bias(leg) + J_p(site)^T (Kp e + Kd e_dot) + J_r^T (K_o e_o - D_o omega_foot),
   the xy reference min-jerk from the lift-off point to the generator's adjusted
   footstep (``swing_reference``), z = ground + lift 16 u^2 (1-u)^2 - depth u^4; feet flat.
   At the phase change SS -> DS the landing foot becomes a support foot whose load ramps
   with s, with the swing PD faded out over ``t_blend``;
7. + small joint damping and posture PD to the keyframe; clipped to the ctrlrange.

Falls: :func:`.mjx_humanoid.fall_detected` (pelvis < 0.6 m, torso tilt > 0.8 rad, a
fall_* contact, non-finite); a fallen robot freezes.

API: ``walk_rollout(n_steps_sim, n_walk_steps=6, step_length=0.15, params=None,
t_ss=0.5, t_ds=0.1, h=None, record=True, **TscParams overrides) -> (TscResult,
TscTrace | None, planned footsteps)``; ``TscResult.fallen`` / ``t_fall`` is the fall
flag / time, plus DCM error RMS/max, slip, the phase step reached and the adjusted
footsteps; ``TscTrace`` holds per-tick signals (CoM, DCM estimate and CoM-DCM, xi_ref,
VRP, CoP, feet, swing reference, load split, torques, ground force). ``rollout(h,
params, footsteps, n_ticks, d0)`` is the jittable core (all parameters traced).
CLI: ``python -m dcmjax.sim.mjx_walk_tsc --steps 20 [--t-ss 0.7 --t-ds 0.2]
[--step-length 0.2] [--stumble 1] [--push dir impulse start dur] [--set name=value ...]``.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from .. import polygon
from ..dcm import DOUBLE, SINGLE, phase_at, straight_walk, walk_duration
from ..gait import FootShape, Gait
from ..generator import GeneratorInputs, GeneratorParams, init_state, tick
from .common import Push, SwingDisturbance, swing_reference
from .mjx_humanoid import Humanoid, com_state, fall_detected, push_wrench, split_cop, standing_data

SOLE_L, SOLE_W = 0.19, 0.095
XI_BUFFER = 32  # ring buffer of measured DCMs for ``xi_delay`` (62 ms at 2 ms steps)


class TscParams(NamedTuple):
    gen: GeneratorParams
    kz: float = 100.0  # CoM height PD [1/s^2]
    dz: float = 20.0  # [1/s]
    k_rot: float = 800.0  # pelvis orientation PD [N m / rad]
    d_rot: float = 80.0  # [N m s / rad]
    kp_sw: float = 3000.0  # swing foot position PD [N/m]
    kd_sw: float = 150.0  # [N s/m]
    kp_swo: float = 150.0  # swing foot orientation PD [N m/rad]
    kd_swo: float = 8.0
    lift: float = 0.05  # swing apex [m]
    depth: float = 0.005  # the swing target ends this far below the ground [m]
    sw_frac: float = 0.85  # the swing reference reaches the footstep at sw_frac * T_SS
    t_blend: float = 0.03  # touchdown: swing PD fades out over this time in DS [s]
    kq: float = 5.0  # posture PD to the keyframe [N m/rad]
    dq: float = 1.0  # joint damping [N m s/rad]
    vel_mix: float = 0.5  # 1: DCM from the pelvis velocity, 0: from the CoM velocity
    ds_time_split: float = 1.0  # 1: DS weight s = t/T_DS, 0: from the CoP position
    pelvis_min: float = 0.6
    tilt_max: float = 0.8
    moment_clip: float = 1.0  # 1: clip the pelvis moment so each foot's effective CoP stays on its sole
    sole_scale: float = 0.8  # ... shrunk by this factor about the sole centre
    mu: float = 0.7  # friction used by the controller: |F_xy| <= mu F_z (the model's is 1.0)
    # the generator sees the measured DCM this late [s] (an estimator's lag; 0: none), at most
    # (XI_BUFFER - 1) physics steps; the controller's own force law uses the current state
    xi_delay: float = 0.0
    # 1: compensate that lag: integrate eq. (1) from the delayed DCM over the CoPs applied
    # since (piecewise constant, exact for the LIP); 0: use the delayed DCM as it is
    xi_predict: float = 0.0
    push: Push = Push(0.0, 0.0, -1.0, 0.1)  # world-frame push(es) on the pelvis (none by default)
    # offset of the swing foot's tracked path (a stumble, Fig. 6); none by default
    swing_dist: SwingDisturbance = SwingDisturbance()


def default_params(t_ss=0.5, t_ds=0.1, com_height=None, stepping=1.0, stumble=0.0, k_xi=3.0, **kw) -> TscParams:
    if com_height is None:
        com_height = 0.9
    gait = Gait(t_ss=t_ss, t_ds=t_ds, com_height=com_height)
    gen = GeneratorParams(gait=gait, foot=FootShape.rectangle(0.10, 0.06), stepping=stepping, stumble=stumble,
                          k_xi=jnp.asarray(np.full(3, k_xi)))
    return TscParams(gen, **kw)


def initial_data(h: Humanoid):
    import mujoco
    from mujoco import mjx

    d = mujoco.MjData(h.mj)
    mujoco.mj_resetDataKeyframe(h.mj, d, h.mj.key("stand").id)
    mujoco.mj_forward(h.mj, d)
    return mjx.put_data(h.mj, d)


def com_height_of(h: Humanoid, d0) -> float:
    com0, _ = com_state(h, d0)
    return float(com0[2] - np.mean(np.asarray(d0.site_xpos[h.foot_sites])[:, 2]))


def walk_footsteps(h: Humanoid, n_steps: int, step_length: float = 0.15, d0=None):
    d0 = initial_data(h) if d0 is None else d0
    sites = np.asarray(d0.site_xpos[h.foot_sites])
    feet = straight_walk(n_steps, step_length, width=float(sites[0, 1] - sites[1, 1]))
    feet[:, 0] += sites[:, 0].mean()
    feet[:, 1] += sites[:, 1].mean()
    return feet


def walk_setup(h: Humanoid, n_steps: int, step_length: float = 0.15, t_ss: float = 0.5, t_ds: float = 0.1, **kw):
    """``(d0, footsteps (n_steps+2, 3), TscParams)`` for a straight walk of ``h`` from its
    standing state: ``d0`` made by MJX itself (:func:`.mjx_humanoid.standing_data`, so its
    index dtypes match what ``mjx.step`` returns under ``jax_enable_x64`` too), footsteps
    from the feet where they stand, the CoM height measured there. ``kw``: overrides for
    :func:`default_params` (stepping, stumble, k_xi, TscParams fields)."""
    d0 = standing_data(h)
    feet = walk_footsteps(h, n_steps, step_length, d0)
    return d0, feet, default_params(t_ss, t_ds, com_height_of(h, d0), **kw)


def ground_force(com, com_vz, cop, z0, b, mass, g, params: TscParams):
    """Total ground reaction force (3,) [N] the controller asks for, step 3 above.

    LIP law F_xy = m (x - p) / b^2 through the CoP p (2,), height PD F_z = m (g + kz (z0 - z)
    - dz v_z) with F_z >= 0; F_xy is scaled into the friction cone |F_xy| <= mu F_z, so a
    saturated push gives up CoM acceleration rather than grip. com: (3,) [m]."""
    f_z = jnp.maximum(mass * (g + params.kz * (z0 - com[2]) - params.dz * com_vz), 0.0)
    f_xy = mass * (com[:2] - cop) / b**2
    f_xy = f_xy * jnp.minimum(1.0, params.mu * f_z / jnp.maximum(polygon.safe_norm(f_xy), 1e-9))
    return jnp.concatenate([f_xy, f_z[None]])


def predict_dcm(xi_late, cops, n, dt, b):
    """The DCM ``n`` physics steps after ``xi_late`` (3,): eq. (1) integrated exactly over
    steps of ``dt`` [s] under the piecewise-constant VRPs ``cops[:n]`` ((m, 2), xy; m >= n,
    the rest ignored). Each step is xi <- g xi + (1 - g) v with g = exp(dt / b), so after n
    steps xi_n = g^n xi_0 + sum_i (1 - g) g^(n-1-i) v_i: one weighted sum, no loop. xy only;
    z is kept. n may be traced."""
    xi_late, cops = jnp.asarray(xi_late), jnp.asarray(cops)
    g = jnp.exp(dt / b)
    i = jnp.arange(cops.shape[0])
    weight = jnp.where(i < n, (1.0 - g) * g ** (n - 1 - i), 0.0)
    return xi_late.at[:2].set(g**n * xi_late[:2] + weight @ cops)


def _vee_err(rmat):
    """Rotation error (3,) world frame that takes R to the identity (small-angle exact sign)."""
    a = rmat - rmat.T
    return -0.5 * jnp.stack([a[2, 1], a[0, 2], a[1, 0]])


def _skew(r):
    z = jnp.zeros_like(r[0])
    return jnp.stack([jnp.stack([z, -r[2], r[1]]), jnp.stack([r[2], z, -r[0]]), jnp.stack([-r[1], r[0], z])])


def _lift(u):
    u = jnp.clip(u, 0.0, 1.0)
    return 16.0 * u**2 * (1.0 - u) ** 2


class TscTrace(NamedTuple):
    t: jnp.ndarray
    com: jnp.ndarray
    xi: jnp.ndarray
    xi_ref: jnp.ndarray
    vrp_cmd: jnp.ndarray
    cop: jnp.ndarray
    feet: jnp.ndarray  # (2, 3)
    swing_ref: jnp.ndarray  # (3,)
    step: jnp.ndarray
    kind: jnp.ndarray
    w: jnp.ndarray  # (2,) load fractions
    pelvis: jnp.ndarray
    pelvis_tilt: jnp.ndarray
    tau: jnp.ndarray
    force: jnp.ndarray
    fallen: jnp.ndarray
    xi_com: jnp.ndarray  # DCM from the whole-body CoM velocity (for comparison)
    # the generator's view, same names as dcmjax.sim.lip.Trace (the figure scripts read both)
    vrp_ref: jnp.ndarray  # (3,)
    footsteps: jnp.ndarray  # (n+1, 3) adjusted footsteps
    index: jnp.ndarray
    xi_error: jnp.ndarray  # (2,) eq. (11) split
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray
    swing: jnp.ndarray  # (3,) swing-foot site in single support (the stance foot's otherwise)
    swing_error: jnp.ndarray  # (2,) r - r_ref fed to the generator
    qpos: jnp.ndarray  # (nq,) the state this tick's control saw (for rendering)


class TscResult(NamedTuple):
    fallen: jnp.ndarray
    t_fall: jnp.ndarray
    xi_err_rms: jnp.ndarray
    xi_err_max: jnp.ndarray
    slip: jnp.ndarray  # total horizontal path of support feet [m]
    slip_max: jnp.ndarray  # max displacement of a foot within one support phase [m]
    final_step: jnp.ndarray  # phase step at the fall (or the end)
    footsteps: jnp.ndarray
    final_xi_error: jnp.ndarray  # |xi - xi_ref| at the last tick [m] (inf after a fall)


def rollout(h: Humanoid, params: TscParams, footsteps, n_ticks: int, d0, record: bool = True):
    from mujoco import mjx

    dtype = d0.qpos.dtype
    params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), params)
    footsteps = jnp.asarray(footsteps, dtype)
    n = footsteps.shape[0] - 1
    gp = params.gen
    sd = params.swing_dist
    dist_step = phase_at(gp.gait, n, sd.start).step  # only the swing under way at sd.start is disturbed
    dt = jnp.asarray(h.mj.opt.timestep, dtype)
    lag_steps = jnp.clip(jnp.round(params.xi_delay / dt), 0, XI_BUFFER - 1).astype(jnp.int32)
    gait = gp.gait
    b = gait.b
    t_sw = params.sw_frac * gait.t_ss  # the swing reference reaches the footstep then
    lo, hi = jnp.asarray(h.ctrl_lo, dtype), jnp.asarray(h.ctrl_hi, dtype)
    vadr = np.asarray(h.vadr)
    legs = [vadr[:6], vadr[6:]]
    q_ref = jnp.asarray(h.q_ref, dtype)
    com0, _ = com_state(h, d0)
    ground = jnp.mean(d0.site_xpos[h.foot_sites][:, 2])
    z0 = com0[2]
    m_tot = h.mass
    g = h.g
    corners_local = jnp.asarray([[SOLE_L / 2, SOLE_W / 2], [-SOLE_L / 2, SOLE_W / 2],
                                 [-SOLE_L / 2, -SOLE_W / 2], [SOLE_L / 2, -SOLE_W / 2]], dtype)
    inf = jnp.asarray(jnp.inf, dtype)
    zero = jnp.asarray(0.0, dtype)

    def foot_of(j):
        return j % 2

    def body(carry, k):
        d, gst, fallen, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, _, xi_buf, cop_buf = carry
        t = k * dt
        com, com_vel = com_state(h, d)
        v_est = params.vel_mix * d.qvel[:3] + (1.0 - params.vel_mix) * com_vel
        xi_now = com + b * v_est
        xi_buf = xi_buf.at[k % XI_BUFFER].set(xi_now)
        lag = jnp.minimum(lag_steps, k)  # before t = lag: the oldest there is
        xi_late = xi_buf[(k - lag) % XI_BUFFER]
        cops_since = cop_buf[(k - lag + jnp.arange(XI_BUFFER - 1)) % XI_BUFFER]
        xi = jnp.where(params.xi_predict > 0.5, predict_dcm(xi_late, cops_since, lag, dt, b), xi_late)
        sites = d.site_xpos[h.foot_sites]
        ph = phase_at(gait, n, t)
        in_ss = ph.kind == SINGLE
        in_ds = ph.kind == DOUBLE
        i = jnp.clip(ph.step, 1, n - 1)
        swing_foot = foot_of(i + 1)
        stance_foot = 1 - swing_foot
        start_xy = liftoff[swing_foot]
        target_old = gst.footsteps[jnp.clip(i + 1, 0, n), :2]
        r_ref_old = swing_reference(start_xy, target_old, ph.local_time, t_sw)
        swing_err = jnp.where(in_ss, sites[swing_foot, :2] - r_ref_old, 0.0)
        gst, out = tick(gp, gst, GeneratorInputs(t, xi, swing_err))
        # support polygon, commanded CoP
        corners = jnp.stack([sites[c, :2] + corners_local for c in range(2)])
        hull = polygon.hull_of_points(corners.reshape(8, 2))
        st_c = corners[stance_foot]
        stance_poly = jnp.concatenate([st_c, jnp.broadcast_to(st_c[-1:], st_c.shape)])
        support = jnp.where(in_ss, stance_poly, hull)
        cop, _ = polygon.project(support, out.vrp_cmd[:2])
        cop_buf = cop_buf.at[k % XI_BUFFER].set(cop)
        force = ground_force(com, v_est[2], cop, z0, b, m_tot, g, params)
        # load split and per-foot CoPs
        w_l_cop, _, _ = split_cop(cop, sites[0, :2], sites[1, :2])
        new_foot = foot_of(ph.step + 1)  # in a walking DS: the foot that just landed
        s = jnp.clip(ph.local_time / gait.t_ds, 0.0, 1.0)
        w_l_time = jnp.where(new_foot == 0, s, 1.0 - s)
        w_l_ds = params.ds_time_split * w_l_time + (1.0 - params.ds_time_split) * w_l_cop
        w_l = jnp.where(in_ss, (stance_foot == 0).astype(dtype), jnp.where(in_ds, w_l_ds, w_l_cop))
        w = jnp.stack([w_l, 1.0 - w_l])
        r = cop - (w[0] * sites[0, :2] + w[1] * sites[1, :2])
        cops = []
        for c in range(2):
            pc, _ = polygon.project(corners[c], sites[c, :2] + r)
            cops.append(jnp.where(in_ss, cop, pc))
        # pelvis orientation moment
        pel_R = d.xmat[h.pelvis]
        omega_pel = pel_R @ d.qvel[3:6]  # free joint angular velocity is in the body frame
        moment = params.k_rot * _vee_err(pel_R) - params.d_rot * omega_pel
        # swing reference (with the adjusted footstep)
        target = gst.footsteps[jnp.clip(i + 1, 0, n), :2]
        u = ph.local_time / t_sw
        xy_gen = swing_reference(start_xy, target, ph.local_time, t_sw)  # the generator's r_ref
        # a stumble: the tracked path is offset (a force the swing PD does not reject), so the
        # foot lands off its footstep and r - r_ref shows the offset
        disturbed = (ph.step == dist_step) & (sd.start >= 0.0)
        off = jnp.where(disturbed, sd.displacement(t), 0.0)
        off1 = jnp.where(disturbed & in_ss, sd.displacement(t + dt), 0.0)
        xy_ref = xy_gen + jnp.where(in_ss, off, 0.0)
        xy_ref1 = swing_reference(start_xy, target, ph.local_time + dt, t_sw) + off1
        z_of = lambda uu: ground + params.lift * _lift(uu) - params.depth * jnp.clip(uu, 0.0, 1.0) ** 4
        z_ref, z_ref1 = z_of(u), z_of(u + dt / t_sw)
        p_ref = jnp.concatenate([xy_ref, z_ref[None]])
        v_ref = (jnp.concatenate([xy_ref1, z_ref1[None]]) - p_ref) / dt
        # landing foot in DS: the final swing target, PD fading out
        # (with eq. (27) on, the generator has already moved the footstep to where it landed)
        p_land = jnp.concatenate([target + (1.0 - gp.stumble) * off, (ground - params.depth)[None]])
        blend = jnp.clip(1.0 - ph.local_time / jnp.maximum(params.t_blend, 1e-6), 0.0, 1.0)
        tau = jnp.zeros(12, dtype)
        q, qd = d.qpos[h.qadr], d.qvel[vadr]
        tau = tau + params.kq * (q_ref - q) - params.dq * qd
        for c in range(2):
            cols = legs[c]
            jp_full, jr_full = mjx.jac(h.mx, d, sites[c], h.foot_bodies[c])  # (nv, 3) each
            jp_site, jr = jp_full[cols], jr_full[cols]  # (6, 3)
            point = jnp.concatenate([cops[c], sites[c, 2:]])
            # J_p(point) = J_p(site) - skew(point - site) J_r   (v_pt = v_site + w x r)
            jp_pt = jp_site - jr @ _skew(point - sites[c]).T
            bias = d.qfrc_bias[cols]
            # the pure moment M reaches the ground too: it moves this foot's CoP by
            # (-M_y, M_x) / F_z; clip that shift to the (shrunk) sole
            fz = jnp.maximum(force[2], 1.0)
            dp = jnp.stack([-moment[1], moment[0]]) / fz
            small = sites[c, :2] + params.sole_scale * corners_local
            p_eff, _ = polygon.project(small, cops[c] + dp)
            p_base, _ = polygon.project(small, cops[c])
            dp_c = p_eff - p_base  # zero when M is zero
            m_clip = jnp.stack([dp_c[1] * fz, -dp_c[0] * fz, moment[2]])
            m_c = params.moment_clip * m_clip + (1.0 - params.moment_clip) * moment
            tau_sup = bias - jp_pt @ (w[c] * force) - jr @ (w[c] * m_c)
            # swing task
            v_foot = jp_full.T @ d.qvel
            om_foot = jr_full.T @ d.qvel
            f_sw = params.kp_sw * (p_ref - sites[c]) + params.kd_sw * (v_ref - v_foot)
            m_sw = params.kp_swo * _vee_err(d.xmat[h.foot_bodies[c]]) - params.kd_swo * om_foot
            tau_sw = bias + jp_site @ f_sw + jr @ m_sw
            f_land = params.kp_sw * (p_land - sites[c]) - params.kd_sw * v_foot
            tau_land = jp_site @ f_land + jr @ m_sw
            is_swing = in_ss & (swing_foot == c)
            is_land = in_ds & (new_foot == c)
            tau_c = jnp.where(is_swing, tau_sw, tau_sup + jnp.where(is_land, blend, 0.0) * tau_land)
            tau = tau.at[6 * c:6 * c + 6].add(tau_c)
        tau = jnp.clip(tau, lo, hi)
        xfrc = push_wrench(h, params.push, t, d.xfrc_applied.shape[0], dtype)
        d_next = mjx.step(h.mx, d.replace(ctrl=tau, xfrc_applied=xfrc))
        falls = fall_detected(h, params, d_next)
        freeze = fallen | falls
        d_new = jax.tree_util.tree_map(lambda a_, o: jnp.where(freeze, o, a_), d_next, d)
        t_fall = jnp.where(falls & ~fallen, t + dt, t_fall)
        err = polygon.safe_norm((xi_now - out.xi_ref)[:2])
        ok = ~fallen
        se2 = se2 + jnp.where(ok, err**2, 0.0)
        emax = jnp.where(ok, jnp.maximum(emax, err), emax)
        cnt = cnt + ok.astype(dtype)
        new_sites = d_next.site_xpos[h.foot_sites][:, :2]
        stance_mask = jnp.asarray([~(in_ss & (swing_foot == c)) for c in range(2)])
        # slip is counted only on loaded feet (w > 0.3): a foot lands moving a little
        loaded = stance_mask & (w > 0.3)
        moved = jnp.sqrt(jnp.sum((new_sites - sites[:, :2]) ** 2, axis=1) + 1e-30)
        slip = slip + jnp.where(ok, jnp.sum(jnp.where(loaded, moved, 0.0)), 0.0)
        anchor = jnp.where(loaded[:, None], anchor, new_sites)
        disp = jnp.sqrt(jnp.sum((new_sites - anchor) ** 2, axis=1) + 1e-30)
        slip_max = jnp.where(ok, jnp.maximum(slip_max, jnp.max(jnp.where(loaded, disp, 0.0))), slip_max)
        liftoff = jnp.where(stance_mask[:, None], new_sites, liftoff)
        rec = None
        if record:
            tilt = jnp.arccos(jnp.clip(d.xmat[h.torso, 2, 2], -1.0, 1.0))
            swing_ref = jnp.concatenate([xy_gen, z_ref[None]])
            rec = TscTrace(t, com, xi_now, out.xi_ref, out.vrp_cmd, cop, sites, swing_ref, out.step, out.kind, w,
                           d.xpos[h.pelvis], tilt, tau, force, fallen, com + b * com_vel, out.vrp_ref,
                           out.footsteps, out.index, out.xi_error, out.xi_error_ankle, out.xi_error_step,
                           sites[jnp.where(in_ss, swing_foot, stance_foot)], swing_err, d.qpos)
        return (d_new, gst, freeze, t_fall, se2, emax, cnt, slip, anchor, slip_max, liftoff, err, xi_buf,
                cop_buf), rec

    f0 = d0.site_xpos[h.foot_sites][:, :2]
    carry0 = (d0, init_state(footsteps), jnp.asarray(False), inf, zero, zero, zero, zero, f0, zero, f0, zero,
              jnp.zeros((XI_BUFFER, 3), dtype), jnp.zeros((XI_BUFFER, 2), dtype))
    carry, trace = jax.lax.scan(body, carry0, jnp.arange(n_ticks))
    d, gst, fallen, t_fall, se2, emax, cnt, slip, _, slip_max, _, last_err, _, _ = carry
    ph = phase_at(gait, n, jnp.minimum(t_fall, n_ticks * dt))
    res = TscResult(fallen, t_fall, jnp.sqrt(se2 / jnp.maximum(cnt, 1.0)), emax, slip, slip_max, ph.step,
                    gst.footsteps, jnp.where(fallen, inf, last_err))
    return res, trace


def landed_footsteps(trace: TscTrace, gait: Gait, n: int):
    """Where each footstep really landed: ``(xy (n+1, 2) [m], tick (n+1,))``, the foot's site
    at the middle of the double support after its touchdown and that tick's index
    (footsteps 0, 1: the start, tick 0; NaN / -1 when the walk fell or the run ended
    before). ``trace``: one robot's NumPy trace."""
    t = np.asarray(trace.t)
    feet = np.asarray(trace.feet)
    xy = np.full((n + 1, 2), np.nan)
    tick = np.full(n + 1, -1)
    xy[:2], tick[:2] = feet[0, :2, :2], 0
    for k in range(2, n + 1):
        t_mid = gait.single_support_start(k - 1) + float(gait.t_ss) + 0.5 * float(gait.t_ds)
        j = int(np.searchsorted(t, t_mid))
        if j >= len(t) or np.asarray(trace.fallen)[j]:
            break
        xy[k], tick[k] = feet[j, k % 2, :2], j
    return xy, tick


def as_lip_result(res: TscResult, footsteps, trace=None, xi_tol: float = 0.05):
    """The outcome as a :class:`dcmjax.sim.lip.RolloutResult` (recovered = not fallen and
    the final DCM error below ``xi_tol`` [m], as on the LIP), so that the figure scripts
    read both simulators alike."""
    from .lip import RolloutResult

    change = jnp.linalg.norm(res.footsteps[..., :2] - jnp.asarray(footsteps)[..., :2], axis=-1)
    recovered = ~res.fallen & (res.final_xi_error < xi_tol)
    return RolloutResult(recovered, res.t_fall, res.xi_err_max, change, res.final_xi_error, trace)


_CACHE: dict = {}


def walk_rollout(n_steps_sim: int, n_walk_steps: int = 6, step_length: float = 0.15, params: TscParams | None = None,
                 t_ss: float = 0.5, t_ds: float = 0.1, h: Humanoid | None = None, record: bool = True, **kw):
    """Walk ``n_walk_steps`` steps (+ a closing step) for ``n_steps_sim`` physics steps (2 ms).

    Returns ``(TscResult, TscTrace or None, footsteps)``; ``TscResult.fallen`` is the fall
    flag, ``t_fall`` its time. ``kw`` overrides :class:`TscParams` fields."""
    h = Humanoid.load() if h is None else h
    d0 = initial_data(h)
    feet = walk_footsteps(h, n_walk_steps, step_length, d0)
    if params is None:
        params = default_params(t_ss, t_ds, com_height_of(h, d0), **kw)
    key = (id(h), int(n_steps_sim), feet.shape, bool(record))
    if key not in _CACHE:
        _CACHE[key] = (h, jax.jit(lambda p, fs, d: rollout(h, p, fs, n_steps_sim, d, record)))
    res, tr = _CACHE[key][1](params, feet, d0)
    return res, tr, feet


def _main():
    import argparse
    import time

    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=6)
    ap.add_argument("--seconds", type=float, default=None)
    ap.add_argument("--set", nargs="*", default=[], help="name=value TscParams overrides")
    ap.add_argument("--stepping", type=float, default=1.0)
    ap.add_argument("--stumble", type=float, default=0.0)
    ap.add_argument("--k-xi", type=float, default=3.0)
    ap.add_argument("--t-ss", type=float, default=0.5)
    ap.add_argument("--t-ds", type=float, default=0.1)
    ap.add_argument("--step-length", type=float, default=0.15)
    ap.add_argument("--push", type=float, nargs=4, default=None, help="direction [rad], impulse [N s], start, duration")
    ap.add_argument("--save", default=None)
    a = ap.parse_args()
    h = Humanoid.load()
    d0 = initial_data(h)
    kw = {s.split("=")[0]: float(s.split("=")[1]) for s in a.set}
    p = default_params(a.t_ss, a.t_ds, com_height_of(h, d0), stepping=a.stepping, stumble=a.stumble, k_xi=a.k_xi, **kw)
    if a.push is not None:
        p = p._replace(push=Push(*a.push))
    dur = float(walk_duration(p.gen.gait, a.steps + 3)) + 1.0 if a.seconds is None else a.seconds
    n = int(round(dur / h.mj.opt.timestep))
    t0 = time.time()
    res, tr, feet = walk_rollout(n, a.steps, a.step_length, params=p, h=h)
    res = jax.block_until_ready(res)
    print(f"compile+run {time.time() - t0:.1f}s, {dur:.2f}s simulated")
    tr = jax.tree_util.tree_map(np.asarray, tr)
    print(f"fallen={bool(res.fallen)} t_fall={float(res.t_fall):.3f} step={int(res.final_step)} "
          f"xi_err rms={float(res.xi_err_rms) * 100:.2f}cm max={float(res.xi_err_max) * 100:.2f}cm "
          f"slip={float(res.slip) * 100:.2f}cm slip_max={float(res.slip_max) * 100:.2f}cm")
    ok = ~tr.fallen & (tr.kind != 0)
    e_com = np.linalg.norm((tr.xi_com - tr.xi_ref)[ok, :2], axis=1)
    e_est = np.linalg.norm((tr.xi - tr.xi_ref)[ok, :2], axis=1)
    print(f"walking phases only: xi_err(estimate) rms={np.sqrt(np.mean(e_est**2)) * 100:.2f}cm max={e_est.max() * 100:.2f}cm; "
          f"xi_err(whole-body CoM DCM) rms={np.sqrt(np.mean(e_com**2)) * 100:.2f}cm max={e_com.max() * 100:.2f}cm")
    for tt in np.arange(0, dur, 0.1):
        k = min(int(round(tt / 0.002)), n - 1)
        if tr.fallen[k]:
            break
        print(f"t={tr.t[k]:.2f} st={tr.step[k]} kd={tr.kind[k]} com={np.round(tr.com[k], 3)} "
              f"e={np.round((tr.xi[k] - tr.xi_ref[k])[:2], 3)} cop={np.round(tr.cop[k], 3)} w={np.round(tr.w[k], 2)} "
              f"L={np.round(tr.feet[k, 0], 3)} R={np.round(tr.feet[k, 1], 3)} sw={np.round(tr.swing_ref[k], 3)} "
              f"tilt={tr.pelvis_tilt[k]:.3f} pz={tr.pelvis[k, 2]:.3f}")
    print("footsteps adjusted - planned:", np.round(np.asarray(res.footsteps) - feet, 3)[:, :2].tolist())
    if a.save:
        np.savez(a.save, **tr._asdict())


if __name__ == "__main__":
    _main()
