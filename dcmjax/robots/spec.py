"""Robot files: a small TOML schema, read with ``tomllib`` and checked before any model is built.

A robot file names the MJCF and six things in it; everything else has a default derived
from the model (see :mod:`dcmjax.robots.model`). Required keys::

    mjcf = "g1.xml"            # MJCF of the robot on a floor (relative to this file)
    keyframe = "knees_bent"    # standing pose to start from
    root_body = "pelvis"       # the floating base (carries the free joint)
    torso_body = "torso_link"  # whose tilt is a fall criterion (may equal root_body)
    left_sole = "left_foot"    # box geoms: their x/y half-sizes and pose are the soles
    right_sole = "right_foot"

Optional keys (:data:`OPTIONAL`): ``name``, ``timestep`` [s], ``mass`` [kg] (scales every
body), ``t_ss``, ``t_ds`` [s], ``step_length``, ``com_height`` [m], ``max_step_x``,
``max_step_y``, ``min_step_width`` [m], ``fall_root_height`` [m, world z],
``fall_tilt`` [rad], ``virtual_foot`` = [length, width] [m], ``k_xi`` [1/s],
``hold_kp`` [N m/rad], ``hold_kd`` [N m s/rad] (the joints off the legs), and a
``[controller]`` table of walking-controller gains (field names of
:class:`dcmjax.sim.mjx_walk_tsc.TscParams`).

A relative ``mjcf`` is looked up beside the robot file, then in each folder of the
``DCMJAX_MODEL_PATH`` environment variable (``:``-separated), so the packaged files can
point at a user's own Menagerie / Playground checkout.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import tomllib

REQUIRED = ("mjcf", "keyframe", "root_body", "torso_body", "left_sole", "right_sole")
POSITIVE = ("timestep", "mass", "t_ss", "t_ds", "step_length", "com_height", "max_step_x", "min_step_width",
            "fall_tilt", "k_xi")
NONNEGATIVE = ("max_step_y", "hold_kp", "hold_kd")
REAL = ("fall_root_height",)
OPTIONAL = ("name", "virtual_foot", "controller") + POSITIVE + NONNEGATIVE + REAL
PACKAGE_DIR = os.path.dirname(os.path.abspath(__file__))


@dataclasses.dataclass(frozen=True)
class RobotFile:
    """A parsed, checked robot file. ``mjcf``: absolute path; ``options``: the optional keys
    given (a dict); ``sha256``: hash over the bytes of the robot file, the MJCF and the XML files it
    includes (:func:`model_files`)."""

    path: str
    name: str
    mjcf: str
    keyframe: str
    root_body: str
    torso_body: str
    left_sole: str
    right_sole: str
    options: dict
    sha256: str


def packaged_robots() -> list:
    """Names of the robot files shipped in this package (``toro``, ``unitree_g1``)."""
    return sorted(f[:-5] for f in os.listdir(PACKAGE_DIR) if f.endswith(".toml"))


def resolve_robot_path(path_or_name: str) -> str:
    """A packaged robot's name, or a path to a robot file -> the file's absolute path."""
    if not isinstance(path_or_name, (str, os.PathLike)):
        raise ValueError(f"robot: expected a name or a path, got {path_or_name!r}")
    p = os.fspath(path_or_name)
    if os.path.isfile(p):
        return os.path.abspath(p)
    packaged = os.path.join(PACKAGE_DIR, p + ".toml")
    if os.sep not in p and os.path.isfile(packaged):
        return packaged
    raise ValueError(f"robot: no robot file {p!r} (not a file; packaged robots: {', '.join(packaged_robots())})")


def _find_mjcf(value: str, base: str) -> str | None:
    if os.path.isabs(value):
        return value if os.path.isfile(value) else None
    dirs = [base] + [d for d in os.environ.get("DCMJAX_MODEL_PATH", "").split(os.pathsep) if d]
    for d in dirs:
        cand = os.path.join(d, value)
        if os.path.isfile(cand):
            return os.path.abspath(cand)
    return None


def model_files(mjcf: str) -> list:
    """The MJCF and every XML file it includes (``<include file=...>``, recursively; a path
    relative to the including file's folder, else to the main file's, as MuJoCo looks for
    it), in order: what the robot's hash covers. Meshes and textures are not included."""
    import xml.etree.ElementTree as ET

    out, todo, main_dir = [], [os.path.abspath(mjcf)], os.path.dirname(os.path.abspath(mjcf))
    while todo:
        path = todo.pop(0)
        if path in out:
            continue
        out.append(path)
        try:
            tree = ET.parse(path)
        except (ET.ParseError, OSError):
            continue  # MuJoCo reports a bad file when the model is built
        for inc in tree.iter("include"):
            f = inc.get("file")
            if not f:
                continue
            for d in (os.path.dirname(path), main_dir):
                cand = f if os.path.isabs(f) else os.path.join(d, f)
                if os.path.isfile(cand):
                    todo.append(os.path.abspath(cand))
                    break
    return out


def _number(key, v, kind):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValueError(f"{key}: must be a finite number, got {v!r}")
    if kind == "positive" and not v > 0:
        raise ValueError(f"{key}: must be > 0, got {v!r}")
    if kind == "nonnegative" and not v >= 0:
        raise ValueError(f"{key}: must be >= 0, got {v!r}")
    return float(v)


def check_options(raw: dict) -> dict:
    """The optional keys of a robot file, type- and sign-checked (ValueError naming the key)."""
    out = {}
    for key, v in raw.items():
        if key in POSITIVE:
            out[key] = _number(key, v, "positive")
        elif key in NONNEGATIVE:
            out[key] = _number(key, v, "nonnegative")
        elif key in REAL:
            out[key] = _number(key, v, "real")
        elif key == "name":
            if not isinstance(v, str) or not v:
                raise ValueError(f"name: must be a non-empty string, got {v!r}")
            out[key] = v
        elif key == "virtual_foot":
            if not isinstance(v, list) or len(v) != 2:
                raise ValueError(f"virtual_foot: must be [length, width] in m, got {v!r}")
            out[key] = tuple(_number("virtual_foot", x, "positive") for x in v)
        elif key == "controller":
            if not isinstance(v, dict):
                raise ValueError(f"controller: must be a table of gains, got {v!r}")
            out[key] = {k: _number(f"controller.{k}", x, "real") for k, x in v.items()}
    return out


def read_robot_file(path_or_name: str, mjcf: str | None = None) -> RobotFile:
    """Parse and check a robot file (no model is loaded). ``mjcf``: overrides the file's
    ``mjcf`` key (e.g. a user's own checkout of the model). Every problem is a
    ``ValueError`` that names the key."""
    path = resolve_robot_path(path_or_name)
    try:
        with open(path, "rb") as f:
            raw_bytes = f.read()
        raw = tomllib.loads(raw_bytes.decode())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as e:
        raise ValueError(f"robot: {path} is not valid TOML: {e}") from None
    unknown = sorted(set(raw) - set(REQUIRED) - set(OPTIONAL))
    if unknown:
        raise ValueError(f"{unknown[0]}: unknown key in {path} (allowed: {', '.join(REQUIRED + OPTIONAL)})")
    for key in REQUIRED:
        if key not in raw:
            raise ValueError(f"{key}: missing in {path} (required: {', '.join(REQUIRED)})")
        if not isinstance(raw[key], str) or not raw[key]:
            raise ValueError(f"{key}: must be a non-empty string, got {raw[key]!r}")
    if raw["left_sole"] == raw["right_sole"]:
        raise ValueError(f"right_sole: the same geom as left_sole ({raw['left_sole']!r})")
    base = os.path.dirname(path)
    given = mjcf if mjcf is not None else raw["mjcf"]
    found = _find_mjcf(os.fspath(given), base if mjcf is None else os.getcwd())
    if found is None:
        raise ValueError(f"mjcf: file {given!r} not found (relative to {base} or DCMJAX_MODEL_PATH); "
                         "point it at the model in your Menagerie / Playground checkout (--mjcf PATH)")
    options = check_options({k: v for k, v in raw.items() if k not in REQUIRED})
    h = hashlib.sha256(raw_bytes)
    for part in model_files(found):
        with open(part, "rb") as f:
            h.update(b"\0" + f.read())
    sha = h.hexdigest()
    name = options.pop("name", os.path.splitext(os.path.basename(path))[0])
    return RobotFile(path, name, found, raw["keyframe"], raw["root_body"], raw["torso_body"], raw["left_sole"],
                     raw["right_sole"], options, sha)
