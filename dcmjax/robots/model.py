"""Any MJCF humanoid -> a :class:`Robot`: torque motors, legs, soles, limits, keyframe.

What is derived, and how (``load_robot``):

* **actuators** become torque motors (``mujoco.MjSpec``; gain 1, no bias, no dynamics,
  gear 1, ctrl = joint torque [N m]); the torque limit is the actuator's force range x
  gear, else the joint's ``actuatorfrcrange``, else (a motor) its control range x gear,
  else (a position servo with no force limit) its kp x half the joint range, (a velocity
  servo) its kv x its largest speed command. A servo's own gains
  (kp, kv) become the hold gains of a joint off the legs (a velocity servo has no kp: the
  default stiffness, limit / 0.2 rad, holds it). Every actuator must drive one
  hinge or slide joint. Nothing else in the model changes (but ``timestep``/``mass``).
* **legs**: the joints on the kinematic chain from ``root_body`` down to each sole's body;
  each must be actuated. A joint on both chains (a waist between the root and the hips)
  belongs to both legs' stance terms, and is held at the keyframe like the rest.
* **soles**: box geoms; the contact point is the centre of the box's lower face, the
  support polygon its x/y half-sizes; its z axis must point up at the keyframe.
* **falls**: root height, torso tilt, non-finite state, and any floor contact of a geom
  that is not on a foot (geoms of the world body are the floor).
* **defaults** (gait, step limits, fall thresholds, virtual foot, controller gains) from
  the keyframe: see :func:`derived_defaults`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .spec import RobotFile, read_robot_file

REFERENCE_MASS = 76.0  # [kg] the TORO-like humanoid the controller's force gains were tuned on


@dataclasses.dataclass(frozen=True, eq=False)
class Robot:
    """A humanoid ready for the MJX controller (NumPy indices, never traced).

    mj, mx: MuJoCo and MJX models (actuators converted to torque motors).
    qadr, vadr: (nu,) qpos / qvel addresses of the actuated joints, in actuator order.
    q_ref: (nu,) their keyframe angles [rad]. ctrl_lo, ctrl_hi: (nu,) torque limits [N m].
    leg_mask: (2, nu) bool, actuated joint on the left / right leg's chain.
    hold_kp, hold_kd: (nu,) joint PD gains that hold the joints off the legs (and the
    shared ones) at the keyframe [N m/rad], [N m s/rad].
    sole_geoms, sole_bodies: (2,) left, right. sole_half: (2, 2) x/y half-sizes [m];
    sole_hz: (2,) box half-heights [m]. sole_rot0: (2, 3, 3) flat target orientation of
    each sole (keyframe yaw). root, torso: body ids; root_qadr, root_vadr: the free
    joint's addresses; root_rot0: (3, 3) keyframe root orientation.
    floor_mask, foot_mask: (ngeom,) bool. fall_geoms: geoms that may touch the floor off
    the feet (empty for feet-only scenes). mass [kg], g [m/s^2], qpos0: keyframe (nq,),
    ground: sole height at the keyframe [m], defaults: :func:`derived_defaults`.
    """

    name: str
    file: RobotFile
    mj: object
    mx: object
    qadr: np.ndarray
    vadr: np.ndarray
    q_ref: np.ndarray
    ctrl_lo: np.ndarray
    ctrl_hi: np.ndarray
    leg_mask: np.ndarray
    hold_kp: np.ndarray
    hold_kd: np.ndarray
    sole_geoms: np.ndarray
    sole_bodies: np.ndarray
    sole_half: np.ndarray
    sole_hz: np.ndarray
    sole_rot0: np.ndarray
    root: int
    root_qadr: int
    root_vadr: int
    root_rot0: np.ndarray
    torso: int
    floor_mask: np.ndarray
    foot_mask: np.ndarray
    fall_geoms: np.ndarray
    mass: float
    g: float
    qpos0: np.ndarray
    ground: float
    defaults: dict

    @property
    def sha256(self) -> str:
        return self.file.sha256

    def digest(self) -> str:
        """sha256 of everything a rollout reads from the robot: its files, the MJX model's
        values and every index, limit, gain and default (the key of its exported programs,
        :mod:`dcmjax.aot`)."""
        import json

        from ..aot import value_digest

        rest = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in ("mj", "mx", "file",
                                                                                                  "defaults")}
        return value_digest(self.sha256, json.dumps(self.defaults, sort_keys=True, default=repr), self.mx, rest)

    def describe(self) -> dict:
        """Name, files, hash: what an experiment's output records about the robot."""
        return {"name": self.name, "robot_file": self.file.path, "mjcf": self.file.mjcf, "sha256": self.sha256,
                "mass_kg": self.mass, "nu": int(self.mj.nu), "legs": [int(m.sum()) for m in self.leg_mask]}


def _servo_gains(a):
    """(kp, kv) of actuator ``a`` (MjSpec) in joint space [N m/rad], [N m s/rad]: a servo's
    bias is -kp q - kv qdot (a velocity servo has kp = 0); (0, 0) for a motor."""
    import mujoco

    if a.biastype != mujoco.mjtBias.mjBIAS_AFFINE:
        return 0.0, 0.0
    gear = abs(float(a.gear[0]))
    return abs(float(a.biasprm[1])) * gear, abs(float(a.biasprm[2])) * gear


def _torque_limit(a, m_orig, j, kp: float, kv: float):
    """Joint-torque limit (lo, hi) [N m] of actuator ``a`` (MjSpec) driving joint id ``j``,
    whose servo gains are ``kp``, ``kv`` (:func:`_servo_gains`)."""
    import mujoco

    gear = float(a.gear[0])
    if a.forcelimited == mujoco.mjtLimited.mjLIMITED_TRUE or (
            a.forcelimited == mujoco.mjtLimited.mjLIMITED_AUTO and a.forcerange[1] > a.forcerange[0]):
        lim = np.asarray(a.forcerange, float) * abs(gear)
    elif m_orig.jnt_actfrclimited[j] and m_orig.jnt_actfrcrange[j, 1] > m_orig.jnt_actfrcrange[j, 0]:
        lim = np.asarray(m_orig.jnt_actfrcrange[j], float)
    elif a.gaintype == mujoco.mjtGain.mjGAIN_FIXED and a.biastype == mujoco.mjtBias.mjBIAS_NONE:
        lim = np.asarray(a.ctrlrange, float) * abs(gear)
    elif kp == 0 and kv > 0:  # a velocity servo: its kv x the largest speed command (the torque from rest)
        k = kv * float(np.max(np.abs(a.ctrlrange)))
        lim = np.array([-k, k])
    else:
        span = 0.5 * float(m_orig.jnt_range[j, 1] - m_orig.jnt_range[j, 0]) if m_orig.jnt_limited[j] else np.pi
        k = (kp if kp > 0 else abs(float(a.gainprm[0]) * gear)) * span
        lim = np.array([-k, k])
    lim = np.sort(lim)
    if not lim[1] > lim[0]:
        raise ValueError(f"actuator {a.name or j}: no usable torque limit (force range, joint actuatorfrcrange, ctrlrange)")
    return lim


def _convert_actuators(spec, m_orig):
    """Turn every actuator of ``spec`` into a torque motor; returns the servo gains
    (kp, kv) per actuator (0 for motors) and the torque limits (nu, 2)."""
    import mujoco

    kp, kv, lims = [], [], []
    for i, a in enumerate(spec.actuators):
        name = a.name or f"#{i}"
        if a.trntype != mujoco.mjtTrn.mjTRN_JOINT:
            raise ValueError(f"actuator {name}: must drive a joint (transmission {a.trntype.name})")
        j = m_orig.actuator_trnid[i, 0]
        if int(m_orig.jnt_type[j]) not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            raise ValueError(f"actuator {name}: its joint must be a hinge or slide")
        kp_a, kv_a = _servo_gains(a)
        kp.append(kp_a)
        kv.append(kv_a)
        lims.append(_torque_limit(a, m_orig, j, kp_a, kv_a))
        a.dyntype, a.gaintype, a.biastype = mujoco.mjtDyn.mjDYN_NONE, mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE
        a.gainprm = np.r_[1.0, np.zeros(len(a.gainprm) - 1)]
        a.biasprm = np.zeros(len(a.biasprm))
        a.dynprm = np.r_[1.0, np.zeros(len(a.dynprm) - 1)]
        a.gear = np.r_[1.0, np.zeros(5)]
        a.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        a.ctrlrange = lims[-1]
        a.forcelimited = mujoco.mjtLimited.mjLIMITED_FALSE
        a.actlimited = mujoco.mjtLimited.mjLIMITED_FALSE
    return np.asarray(kp), np.asarray(kv), np.asarray(lims).reshape(-1, 2)


def _chain_joints(m, body: int, root: int) -> list:
    """Joint ids on the path from ``root`` (excluded) down to ``body`` (included)."""
    out = []
    b = body
    while b != root:
        if b == 0:
            return None
        out += list(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))
        b = m.body_parentid[b]
    return out


def _yaw_rot(rmat):
    yaw = np.arctan2(rmat[1, 0], rmat[0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _id(m, kind: str, name: str, key: str) -> int:
    import mujoco

    obj = {"body": mujoco.mjtObj.mjOBJ_BODY, "geom": mujoco.mjtObj.mjOBJ_GEOM, "key": mujoco.mjtObj.mjOBJ_KEY}[kind]
    i = mujoco.mj_name2id(m, obj, name)
    if i < 0:
        raise ValueError(f"{key}: no {kind} named {name!r} in the model")
    return int(i)


def derived_defaults(rf: RobotFile, com_height: float, width: float, sole_len: float, sole_wid: float,
                     root_height: float, mass: float, friction: float) -> dict:
    """Gait, limits, thresholds and gains: the robot file's values, else derived.

    com_height: keyframe CoM above the soles [m]; width: lateral sole distance [m];
    sole_len, sole_wid: the smaller sole [m]; root_height: keyframe root above the soles.
    Derived: T_SS/T_DS 0.5/0.1 s; step 0.17 Dz (<= 0.15 m); step limits 0.22 Dz (x),
    0.165 Dz (y), min width 0.9 x the standing width; falls below 0.6 x the root height
    or past 0.8 rad tilt; virtual foot (10/19, 6/9.5) of the sole (the paper's ratio);
    force and moment gains x mass / 76 kg; friction used by the controller 0.7 x the
    soles' (the paper's robot: 0.7 of 1).
    """
    o = rf.options
    dz = o.get("com_height", com_height)
    vf = o.get("virtual_foot", (sole_len * 10.0 / 19.0, sole_wid * 6.0 / 9.5))
    if not (vf[0] < sole_len and vf[1] < sole_wid):
        raise ValueError(f"virtual_foot: {vf[0]:.3f} x {vf[1]:.3f} m does not fit strictly inside the sole "
                         f"{sole_len:.3f} x {sole_wid:.3f} m")
    r = mass / REFERENCE_MASS
    gains = {k: v * r for k, v in dict(k_rot=800.0, d_rot=80.0, kp_sw=3000.0, kd_sw=150.0, kp_swo=150.0,
                                        kd_swo=8.0, kq=5.0, dq=1.0).items()}
    gains["mu"] = 0.7 * friction
    gains.update(o.get("controller", {}))
    return dict(t_ss=o.get("t_ss", 0.5), t_ds=o.get("t_ds", 0.1), step_length=o.get("step_length", min(0.15, 0.17 * dz)),
                com_height=dz, max_step_x=o.get("max_step_x", 0.22 * dz), max_step_y=o.get("max_step_y", 0.165 * dz),
                min_step_width=o.get("min_step_width", 0.9 * width), nominal_width=width,
                fall_root_height=o.get("fall_root_height", None), fall_root_fraction=0.6, root_height=root_height,
                fall_tilt=o.get("fall_tilt", 0.8), virtual_foot=tuple(vf), k_xi=o.get("k_xi", 3.0), controller=gains,
                sole=(sole_len, sole_wid))


def build_robot(rf: RobotFile) -> Robot:
    """Load, convert and derive (see the module docstring)."""
    import mujoco
    from mujoco import mjx

    try:
        spec = mujoco.MjSpec.from_file(rf.mjcf)
        m_orig = spec.compile()
    except Exception as e:  # mujoco raises its own error types
        raise ValueError(f"mjcf: {rf.mjcf} does not load in MuJoCo: {e}") from None
    o = rf.options
    key = _id(m_orig, "key", rf.keyframe, "keyframe")
    root = _id(m_orig, "body", rf.root_body, "root_body")
    torso = _id(m_orig, "body", rf.torso_body, "torso_body")
    soles = [_id(m_orig, "geom", n, k) for n, k in ((rf.left_sole, "left_sole"), (rf.right_sole, "right_sole"))]
    for g, k in zip(soles, ("left_sole", "right_sole")):
        if int(m_orig.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_BOX):
            raise ValueError(f"{k}: geom {m_orig.geom(g).name!r} is not a box")
    free = [j for j in range(m_orig.body_jntadr[root], m_orig.body_jntadr[root] + m_orig.body_jntnum[root])
            if int(m_orig.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)]
    if not free:
        raise ValueError(f"root_body: body {rf.root_body!r} has no free joint")
    if m_orig.nu == 0:
        raise ValueError("mjcf: the model has no actuators")
    if "timestep" in o:
        spec.option.timestep = o["timestep"]
    kp, kv, lims = _convert_actuators(spec, m_orig)
    m = spec.compile()
    if "mass" in o:
        f = o["mass"] / float(np.sum(m.body_mass))
        m.body_mass[:] = m.body_mass * f
        m.body_inertia[:] = m.body_inertia * f
    jnt = m.actuator_trnid[:, 0]
    if len(set(jnt.tolist())) != len(jnt):
        raise ValueError("mjcf: two actuators drive the same joint")
    sole_bodies = m.geom_bodyid[soles]
    legs = []
    for b, k in zip(sole_bodies, ("left_sole", "right_sole")):
        chain = _chain_joints(m, int(b), root)
        if chain is None:
            raise ValueError(f"{k}: its body is not below root_body {rf.root_body!r}")
        missing = [m.joint(j).name for j in chain if j not in set(jnt.tolist())]
        if missing:
            raise ValueError(f"{k}: leg joint(s) {missing} have no actuator")
        legs.append(np.isin(jnt, chain))
    if not all(leg.any() for leg in legs):
        raise ValueError("left_sole/right_sole: a leg has no actuated joint between root_body and the sole")
    d = mujoco.MjData(m)
    mujoco.mj_resetDataKeyframe(m, d, key)
    mujoco.mj_forward(m, d)
    half = m.geom_size[soles, :2].copy()
    hz = m.geom_size[soles, 2].copy()
    rot = d.geom_xmat[soles].reshape(2, 3, 3)
    for c, k in enumerate(("left_sole", "right_sole")):
        if rot[c, 2, 2] < 0.95:
            raise ValueError(f"{k}: the box's z axis is not vertical at the keyframe (tilt "
                             f"{np.degrees(np.arccos(np.clip(rot[c, 2, 2], -1, 1))):.0f} deg)")
    pts = d.geom_xpos[soles] - hz[:, None] * rot[:, :, 2]
    ground = float(pts[:, 2].mean())
    if pts[0, 1] <= pts[1, 1]:
        raise ValueError("left_sole: the left sole must lie to the left (+y) of the right one at the keyframe")
    # floor: geoms of the world body; feet: geoms of the sole bodies and their descendants
    floor = m.geom_bodyid == 0
    foot_bodies = {b for b in range(m.nbody) if any(_is_below(m, b, int(s)) for s in sole_bodies)}
    foot = np.isin(m.geom_bodyid, list(foot_bodies))
    fall = _floor_contact_geoms(m, floor, foot)
    lim_abs = np.abs(lims).max(axis=1)
    hold_kp = np.where(kp > 0, kp, lim_abs / 0.2)
    hold_kd = np.where(kv > 0, kv, 0.05 * hold_kp)
    mass = float(np.sum(m.body_mass))
    com = d.subtree_com[root]
    fr = [m.pair_friction[i, 0] for i in range(m.npair) if {m.pair_geom1[i], m.pair_geom2[i]} & set(soles)]
    friction = float(min(fr)) if fr else float(m.geom_friction[soles, 0].min())
    defaults = derived_defaults(rf, float(com[2] - ground), float(pts[0, 1] - pts[1, 1]), float(2 * half[:, 0].min()),
                                float(2 * half[:, 1].min()), float(d.xpos[root, 2] - ground), mass, friction)
    if defaults["fall_root_height"] is None:
        defaults["fall_root_height"] = ground + defaults["fall_root_fraction"] * defaults["root_height"]
    if "hold_kp" in o:
        hold_kp = np.full(m.nu, o["hold_kp"])
    if "hold_kd" in o:
        hold_kd = np.full(m.nu, o["hold_kd"])
    return Robot(rf.name, rf, m, mjx.put_model(m), m.jnt_qposadr[jnt].copy(), m.jnt_dofadr[jnt].copy(),
                 d.qpos[m.jnt_qposadr[jnt]].copy(), lims[:, 0].copy(), lims[:, 1].copy(), np.stack(legs), hold_kp,
                 hold_kd, np.asarray(soles), sole_bodies.copy(), half, hz, np.stack([_yaw_rot(r) for r in rot]), root,
                 int(m.jnt_qposadr[free[0]]), int(m.jnt_dofadr[free[0]]), d.xmat[root].reshape(3, 3).copy(), torso,
                 floor, foot, fall, mass, float(-m.opt.gravity[2]), d.qpos.copy(), ground, defaults)


def _is_below(m, b: int, ancestor: int) -> bool:
    while b > 0:
        if b == ancestor:
            return True
        b = m.body_parentid[b]
    return b == ancestor


def _floor_contact_geoms(m, floor, foot) -> np.ndarray:
    """Geoms off the feet that can touch a floor geom: by explicit pair, or by the
    contype/conaffinity filter."""
    out = set()
    for i in range(m.npair):
        a, b = m.pair_geom1[i], m.pair_geom2[i]
        for x, y in ((a, b), (b, a)):
            if floor[x] and not floor[y] and not foot[y]:
                out.add(int(y))
    for f in np.flatnonzero(floor):
        for g in range(m.ngeom):
            if floor[g] or foot[g]:
                continue
            if (m.geom_contype[g] & m.geom_conaffinity[f]) or (m.geom_contype[f] & m.geom_conaffinity[g]):
                out.add(g)
    return np.asarray(sorted(out), dtype=int)


_LOADED: dict = {}


def load_robot(path_or_name="toro", mjcf: str | None = None) -> Robot:
    """Read a robot file (a packaged name such as ``toro`` / ``unitree_g1``, or a path) and
    build its :class:`Robot`. ``mjcf`` overrides the file's model path. Bad files raise a
    ``ValueError`` naming the key, before anything is compiled. Loaded robots are cached
    (same file, same hash -> the same object, so compiled rollouts are shared)."""
    if isinstance(path_or_name, Robot):
        return path_or_name
    rf = read_robot_file(path_or_name, mjcf)
    key = (rf.path, rf.mjcf, rf.sha256)
    if key not in _LOADED:
        _LOADED[key] = build_robot(rf)
    return _LOADED[key]
