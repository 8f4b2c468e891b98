"""The ``--robot`` / ``--mjcf`` options shared by the experiments, and how the gait,
foot and limit options default to the robot's (robot files: :mod:`dcmjax.robots`)."""

from __future__ import annotations

# the paper's setting (Sec. VI), used by the LIP when no robot is named
PAPER = dict(t_ss=0.5, t_ds=0.1, step_length=0.15, com_height=0.9, mass=76.0, virtual_foot=(0.10, 0.06),
             k_xi=3.0, sole=(0.19, 0.095), step_limits=(0.20, 0.15, 0.18, 0.20))


def add_robot_args(ap, default="toro"):
    ap.add_argument("--robot", default=default, help="robot name (toro, unitree_g1) or path to a robot file")
    ap.add_argument("--mjcf", default=None, help="override the robot file's MJCF path (your own model checkout)")


def params_record(path: str) -> dict:
    """What a sweep runs and records of ``--params``: ``{"file": path, "values": its params}``,
    read once. It is also the sweep's resume fingerprint, so a sweep re-run after the file
    changed (a tuner writes its result to the same path each run) evaluates afresh instead of
    resuming the old parameters' cells."""
    import json

    try:
        with open(path) as f:
            return {"file": path, "values": json.load(f)["params"]}
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ValueError(f"params: {path} is not a tuning result with params ({e})") from None


def load(a):
    """The :class:`dcmjax.robots.Robot` that ``a.robot`` / ``a.mjcf`` name (ValueError naming the key)."""
    from dcmjax.robots import load_robot

    return load_robot(a.robot, mjcf=getattr(a, "mjcf", None))


def resolve(a, default_robot="toro"):
    """Fill the namespace's gait / foot / limit options that are ``None`` from the robot (or
    the paper's setting when no robot is named and ``default_robot`` is None), check them,
    and return the Robot (or None). Adds ``a.sole`` and ``a.step_limits`` (max_dx, max_dy,
    min_width, nominal_width), and reads ``a.params`` (a tuning result's path), where set,
    once into :func:`params_record`'s record. Every bad value is a ValueError naming its option."""
    if getattr(a, "params", None) and not isinstance(a.params, dict):
        a.params = params_record(a.params)
    for key in ("t_ss", "t_ds", "step_length", "com_height", "mass", "k_xi"):
        v = getattr(a, key, None)
        if v is not None and not v > 0:
            raise ValueError(f"{key}: must be > 0, got {v}")
    name = a.robot if getattr(a, "robot", None) is not None else default_robot
    robot = None
    if name is None:
        vals = dict(PAPER)
    else:
        from dcmjax.robots import load_robot

        robot = load_robot(name, mjcf=getattr(a, "mjcf", None))
        df = robot.defaults
        vals = dict(t_ss=df["t_ss"], t_ds=df["t_ds"], step_length=df["step_length"], com_height=df["com_height"],
                    mass=robot.mass, virtual_foot=df["virtual_foot"], k_xi=df["k_xi"], sole=df["sole"],
                    step_limits=(df["max_step_x"], df["max_step_y"], df["min_step_width"], df["nominal_width"]))
    for key, v in vals.items():
        if getattr(a, key, None) is None:
            setattr(a, key, v)
    a.virtual_foot = tuple(a.virtual_foot)
    if not (0 < a.virtual_foot[0] < a.sole[0] and 0 < a.virtual_foot[1] < a.sole[1]):
        raise ValueError(f"virtual_foot: {a.virtual_foot[0]} x {a.virtual_foot[1]} m must fit strictly inside the "
                         f"{'robot' if robot else 'paper'}'s sole {a.sole[0]:.3f} x {a.sole[1]:.3f} m")
    return robot
