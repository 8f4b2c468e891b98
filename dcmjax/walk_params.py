"""The walking controller's tuned parameters (issue 11) and their constraints, by
reparametrisation: what :mod:`dcmjax.tune_walk` optimises and what ``fig5_polar_sweep
--params`` applies.

Parameters (``theta``, unconstrained; :func:`to_params` maps them, :func:`from_params`
inverts):

* ``foot_l``, ``foot_w`` -> the virtual foot's full length / width ``L = L_sole u(.)``,
  ``W = W_sole u(.)``, ``u = eps + (1 - 2 eps) sigmoid``: strictly inside the robot's real
  sole for every theta (the virtual foot decides *when* to step);
* ``k_xi`` -> K_xi in (0.5, 20) 1/s (sigmoid), the DCM tracking gain of eq. (10);
* ``vel_mix`` -> (0, 1) (sigmoid): how much of the DCM estimate's velocity comes from the
  root rather than the whole-body CoM. It decided walking at all on TORO (1.0 oscillates,
  0.0 falls) and it sets how fast a push shows up in xi, i.e. when stepping starts;
* ``k_rot`` -> the root orientation stiffness, ``exp(.)`` x the robot's default, with the
  damping ``d_rot`` scaled with it (same damping ratio). It decided the 30 N s forward push
  on TORO (falls at the default 800, survives at 2500): an upright trunk keeps the
  ground force the LIP law asks for;
* ``sw_frac`` -> (0.6, 1.0) (sigmoid): the fraction of T_SS at which the swing reference
  reaches the adjusted footstep. Earlier lands a moved footstep in time, later swings
  gentler;
* optionally ``replan`` -> (0, 1) (sigmoid, :func:`with_replan_leaf`): the walk's
  re-planning share (``GeneratorParams.replan``), how far the later footsteps follow each
  adjusted one. It decides whether the step after a recovery step is a catch-up step back
  onto the old plan, which is what tips toro over at its boundary (``experiments.walk_limits``);
* optionally ``step_vel_mix`` -> (0, 1) (sigmoid, :func:`with_step_vel_mix_leaf`): the velocity
  mix of the DCM that the *stepping law* judges, apart from ``vel_mix`` (the tracking law's).
  Untuned it is ``vel_mix``'s; tuned apart it lets the tuner choose when a push makes the
  robot step without changing what the force law tracks. On toro's untuned walk the stepping
  law's mix alone at 0.58 holds 285 degrees to 26 N s and more, the tracking law's alone at
  0.58 takes it from 24 to 21 (``experiments.leaf_ablation``-style scan, docs/tune_mjx_walk/LOG.md);
* optionally ``foot_x`` -> the virtual foot's forward shift ``foot_shift = s_max(L) tanh(.)`` [m]
  (:func:`with_foot_shift_leaf`), ``s_max = (1 - 2 eps) min(L / 2, (L_sole - L) / 2)``: the foot
  stays inside the sole and keeps the ankle (the foot centre) inside it for every theta. A
  forward shift gives the ankle set a long toe and a short heel: the ankle takes more of a
  forward DCM error and hands a backward one to the stepping law sooner.

:func:`freeze` holds chosen leaves of a walking objective at their values.
"""

from __future__ import annotations

import json
import math
from typing import Callable, NamedTuple

import jax
import jax.numpy as jnp

K_MIN, K_MAX = 0.5, 20.0
SW_MIN, SW_MAX = 0.6, 1.0
_EPS = 1e-6
NAMES = ("foot_l", "foot_w", "k_xi", "vel_mix", "k_rot", "sw_frac")
# the optional leaves that are shares in (0, 1) through a sigmoid: name -> (the CLI's option
# field ``experiments.tune --tune-...``, what it is)
SHARE_LEAVES = {"replan": ("tune_replan", "re-planning share"),
                "step_vel_mix": ("tune_step_vel_mix", "stepping law's velocity mix")}


class OptionalLeaf(NamedTuple):
    """One optional leaf of theta (:data:`OPTIONAL_LEAVES`): what the tuner's CLI needs to
    add it. ``field``: the option (``experiments.tune --tune-...``) that starts it, the name
    its errors carry; ``param``: the constrained parameter it sets (a key of
    :func:`to_params`); ``check``: ``start -> None`` (ValueError naming ``field``), before
    the robot loads; ``add``: ``(theta, robot, start) -> theta`` with the leaf;
    ``must_tune``: whether a start file (``--init-params``) carrying ``param`` needs the
    option (else the tuner would drop the value without a word)."""

    field: str
    param: str
    check: Callable
    add: Callable
    must_tune: bool


def _sig(x):
    return jax.nn.sigmoid(x)


def _logit(p):
    return math.log(p / (1.0 - p))


def to_params(theta, robot) -> dict:
    """Constrained parameters (dict of scalars): foot_length, foot_width [m], k_xi [1/s],
    vel_mix, k_rot [N m/rad], d_rot [N m s/rad], sw_frac, and ``replan`` / ``step_vel_mix``
    where theta has those leaves."""
    sole_l, sole_w = robot.defaults["sole"]
    u = lambda x: _EPS + (1.0 - 2.0 * _EPS) * _sig(x)
    c = robot.defaults["controller"]
    scale = jnp.exp(theta["k_rot"])
    length = sole_l * u(theta["foot_l"])
    shift = {"foot_shift": foot_shift_max(length, sole_l) * jnp.tanh(theta["foot_x"])} if "foot_x" in theta else {}
    return {"foot_length": length, "foot_width": sole_w * u(theta["foot_w"]),
            "k_xi": K_MIN + (K_MAX - K_MIN) * _sig(theta["k_xi"]), "vel_mix": _sig(theta["vel_mix"]),
            "k_rot": c["k_rot"] * scale, "d_rot": c["d_rot"] * scale,
            "sw_frac": SW_MIN + (SW_MAX - SW_MIN) * _sig(theta["sw_frac"]),
            **{k: _sig(theta[k]) for k in SHARE_LEAVES if k in theta}, **shift}


def foot_shift_max(length, sole_length):
    """The largest forward or backward shift [m] of a virtual foot ``length`` [m] long on a sole
    ``sole_length`` [m] long centred on the ankle: inside the sole and the ankle inside the foot."""
    return (1.0 - 2.0 * _EPS) * jnp.minimum(0.5 * length, 0.5 * (sole_length - length))


def check_foot_shift_start(start) -> None:
    """ValueError naming ``tune_foot_shift`` unless ``start`` is a finite distance [m]."""
    if not math.isfinite(start):
        raise ValueError(f"tune_foot_shift: the start of the virtual foot's shift must be a finite distance in m, got {start}")


def with_foot_shift_leaf(theta: dict, robot, shift0: float) -> dict:
    """``theta`` with the virtual foot's forward shift as a tuned leaf ``foot_x``, started at
    ``shift0`` [m] (:func:`foot_shift_max` of the start's foot length bounds it; ValueError
    naming ``tune_foot_shift`` outside)."""
    check_foot_shift_start(shift0)
    sole_l = robot.defaults["sole"][0]
    length = float(to_params(theta, robot)["foot_length"])
    s_max = float(foot_shift_max(length, sole_l))
    if not abs(shift0) < s_max:
        raise ValueError(f"tune_foot_shift: a {100 * length:.2f} cm virtual foot on {robot.name}'s {100 * sole_l:.1f} cm "
                         f"sole shifts by less than {100 * s_max:.2f} cm either way, got {100 * shift0:.2f} cm")
    return {**theta, "foot_x": math.atanh(shift0 / s_max)}


def check_share_start(name: str, start) -> None:
    """ValueError naming the CLI field of the optional leaf ``name`` unless its start lies in (0, 1)."""
    field, what = SHARE_LEAVES[name]
    if not 0.0 < start < 1.0:
        raise ValueError(f"{field}: the start of the tuned {what} must lie in (0, 1), got {start}")


def with_share_leaf(theta: dict, name: str, start: float) -> dict:
    """``theta`` with the optional leaf ``name`` (a key of :data:`SHARE_LEAVES`) started at ``start``."""
    check_share_start(name, start)
    return {**theta, name: _logit(start)}


def with_replan_leaf(theta: dict, replan0: float) -> dict:
    """``theta`` with the re-planning share as a tuned leaf, started at ``replan0`` in (0, 1):
    ``replan = sigmoid(theta["replan"])``, the walk's ``GeneratorParams.replan`` (how much
    of each footstep adjustment the later footsteps follow; 0 is the paper's walk)."""
    return with_share_leaf(theta, "replan", replan0)


def with_step_vel_mix_leaf(theta: dict, start: float) -> dict:
    """``theta`` with the stepping law's velocity mix as a tuned leaf of its own, started at
    ``start`` in (0, 1): ``step_vel_mix = sigmoid(theta["step_vel_mix"])``, the walk's
    ``TscParams.step_vel_mix`` (the DCM that the push-recovery law judges: 1 from the root
    velocity, 0 from the CoM velocity); ``vel_mix`` then sets the tracking law's alone."""
    return with_share_leaf(theta, "step_vel_mix", start)


def _share(name: str, must_tune: bool) -> OptionalLeaf:
    return OptionalLeaf(SHARE_LEAVES[name][0], name, lambda start: check_share_start(name, start),
                        lambda theta, robot, start: with_share_leaf(theta, name, start), must_tune)


# every optional leaf: theta's name -> how the tuner adds it. The walk's re-planning share can
# also be fixed (``--replan``), so a start file's ``replan`` is not required to be tuned.
OPTIONAL_LEAVES = {"replan": _share("replan", must_tune=False),
                   "step_vel_mix": _share("step_vel_mix", must_tune=True),
                   "foot_x": OptionalLeaf("tune_foot_shift", "foot_shift", check_foot_shift_start,
                                          with_foot_shift_leaf, must_tune=True)}


def from_params(robot, foot_length=None, foot_width=None, k_xi=None, vel_mix=0.5, k_rot=None, sw_frac=0.85,
                **_ignored) -> dict:
    """theta for the given constrained values (default: the robot's defaults)."""
    df = robot.defaults
    sole_l, sole_w = df["sole"]
    foot_length = df["virtual_foot"][0] if foot_length is None else foot_length
    foot_width = df["virtual_foot"][1] if foot_width is None else foot_width
    k_xi = df["k_xi"] if k_xi is None else k_xi
    k_rot = df["controller"]["k_rot"] if k_rot is None else k_rot
    for name, v, lo, hi in (("foot_length", foot_length, 0, sole_l), ("foot_width", foot_width, 0, sole_w),
                            ("k_xi", k_xi, K_MIN, K_MAX), ("vel_mix", vel_mix, 0, 1), ("sw_frac", sw_frac, SW_MIN, SW_MAX)):
        if not lo < v < hi:
            raise ValueError(f"{name}: must lie in ({lo}, {hi}), got {v}")
    un = lambda r: (r - _EPS) / (1.0 - 2.0 * _EPS)
    return {"foot_l": _logit(un(foot_length / sole_l)), "foot_w": _logit(un(foot_width / sole_w)),
            "k_xi": _logit((k_xi - K_MIN) / (K_MAX - K_MIN)), "vel_mix": _logit(vel_mix),
            "k_rot": math.log(k_rot / df["controller"]["k_rot"]), "sw_frac": _logit((sw_frac - SW_MIN) / (SW_MAX - SW_MIN))}


def export_params(theta, robot) -> dict:
    """JSON-ready constrained parameters (what ``fig5_polar_sweep --params`` reads)."""
    return {k: float(v) for k, v in to_params(theta, robot).items()}


def virtual_foot(p: dict):
    """The virtual foot of constrained parameters ``p`` (traced or not): a FootShape rectangle
    ``foot_length`` x ``foot_width`` [m], its centre moved forward along the foot's x by
    ``foot_shift`` [m] where ``p`` carries it (heel ``L/2 - shift``, toe ``L/2 + shift``; 0 is the
    paper's foot, centred on the ankle), so that the ankle set of eqs. (15)/(20) can take a
    forward DCM error further than a backward one."""
    from .gait import FootShape

    foot = FootShape.rectangle(p["foot_length"], p["foot_width"])
    if "foot_shift" not in p:
        return foot
    shift = jnp.asarray(p["foot_shift"], foot.vertices.dtype)
    return FootShape(foot.vertices + jnp.stack([shift, jnp.zeros_like(shift)]))


def apply_params(base, p: dict):
    """A TscParams with the constrained parameters ``p`` (traced or not) applied (and the
    walk's ``replan`` where ``p`` carries it). A new
    ``vel_mix`` is also the stepping law's where ``base`` leaves ``step_vel_mix`` unset (None);
    a robot file's own ``step_vel_mix`` (the G1's 0) stays."""
    gen = base.gen._replace(foot=virtual_foot(p), k_xi=p["k_xi"] * jnp.ones(3))
    if "replan" in p:  # tuned on a re-planning walk (``WalkTuneConfig.replan``)
        gen = gen._replace(replan=p["replan"])
    fields = {k: p[k] for k in ("vel_mix", "step_vel_mix", "k_rot", "d_rot", "sw_frac") if k in p}
    return base._replace(gen=gen, **fields)


def load_params_for(path, robot, field: str = "params") -> dict:
    """The ``params`` of a tuning result (``experiments.tune``, either backend) checked
    against ``robot``: ValueError naming ``field`` where the file lacks them or the virtual
    foot (full length x width [m], moved forward by ``foot_shift`` where set) does not fit strictly
    inside the robot's sole or leaves the foot centre outside it. ``path``
    may also be what a sweep's results record of its ``--params`` (``{"file", "values"}``):
    then the recorded values are the ones checked and returned."""
    try:
        if isinstance(path, dict):
            p, path = path["values"], path.get("file", "the recorded params")
        else:
            p = json.load(open(path))["params"]
        length, width = float(p["foot_length"]), float(p["foot_width"])
        shift = float(p.get("foot_shift", 0.0))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"{field}: {path} is not a tuning result with params.foot_length/foot_width ({e})") from None
    sole = robot.defaults["sole"]
    if not math.isfinite(shift):
        raise ValueError(f"{field}: foot_shift must be a finite distance in m, got {shift} ({path})")
    if not (length + 2 * abs(shift) < sole[0] and width < sole[1]):
        raise ValueError(f"{field}: the tuned virtual foot {length:.3f} x {width:.3f} m (shifted {shift:+.3f} m) "
                         f"does not fit inside {robot.name}'s sole {sole[0]:.3f} x {sole[1]:.3f} m ({path})")
    if not abs(shift) < 0.5 * length:
        raise ValueError(f"{field}: foot_shift {shift:+.3f} m moves the virtual foot off the foot centre "
                         f"(|shift| must be < half its length, {0.5 * length:.3f} m; {path})")
    return p


def check_freeze(names, theta_names) -> None:
    """ValueError naming ``freeze`` unless ``names`` are distinct leaves of theta
    (``theta_names``) and at least one leaf is left to tune."""
    names, theta_names = list(names), list(theta_names)
    unknown = [n for n in names if n not in theta_names]
    if unknown:
        raise ValueError(f"freeze: {unknown} are not tuned leaves; the leaves are {theta_names}")
    if len(set(names)) != len(names):
        raise ValueError(f"freeze: a leaf is named twice in {names}")
    if set(names) >= set(theta_names):
        raise ValueError(f"freeze: every leaf would be frozen ({names}); leave at least one to tune")


def freeze(obj, theta, names):
    """The objective over the leaves of ``theta`` not in ``names``, those in ``names`` held
    at their values in ``theta`` (e.g. leaves known to trade one push sector for another).
    Returns (objective, the free leaves of theta); :func:`dcmjax.tune_walk.tune` on them returns the whole
    theta, and its log exports every parameter. Fewer leaves also cost less: forward mode
    carries one tangent per free leaf, and the smoothed gradient's estimate is less noisy
    (its variance grows with the dimension)."""
    check_freeze(names, list(theta))
    fixed = {**obj.fixed, **{k: jnp.asarray(theta[k], obj.dtype) for k in names}}
    free = {k: v for k, v in theta.items() if k not in fixed}
    inner = obj.value

    def value(theta_free):
        return inner({**fixed, **theta_free})

    return obj._replace(value=value, fixed=fixed), free
