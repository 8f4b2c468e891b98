"""Render one push on the full-body MJX humanoid, standing or walking: a strip of offscreen frames.

    python -m experiments.render_push --out out/render [--impulse 25] [--direction 180]
    python -m experiments.render_push --walking --out out/render [--impulse 30] [--direction 180]
    python -m experiments.render_push --walking --gif docs/walk_push.gif [--mp4 FILE]

``--walking``: the humanoid walks on the DCM generator (:mod:`dcmjax.sim.mjx_walk_tsc`,
0.15 m steps, T_SS/T_DS from ``--t-ss``/``--t-ds``) and the push acts ``--push-time`` s into
the single support of step 3 (right stance), as in the sweep; the camera follows the
reference DCM xi_ref (white dashed line), each title gives the DCM error |xi - xi_ref|,
and the footsteps the generator holds are drawn as flat boxes (planned: grey, adjusted
by the stepping strategy: orange). Writes DIR/walk_push_strip.png. Without it:

Simulates one push on the pelvis (dcmjax.sim.mjx_humanoid: the same controller, push
wrench and fall check as ``rollout``, in a jitted ``lax.scan`` that also keeps qpos at
every physics step, which ``rollout(record=True)`` does not return), then replays the
states in MuJoCo and renders ``--frames`` frames over the ``--window`` seconds from the
push start with a free side camera (looking across the push direction, so the push
points to the right of the image unless ``--azimuth`` is given). The push force is
drawn as a red arrow while it acts; each frame overlays the standing point (white dashed
line, the camera's look-at point) and the CoM (orange), and its title gives the time
after the push start and the CoM offset along the push.

Writes DIR/push_strip.png (frames side by side, time after the push start in each
title).

``--gif FILE`` / ``--mp4 FILE``: an animation in real time over ``--clip`` (default 0.5 s
before to 2.5 s after the push start) at ``--fps`` (15) and ``--anim-size`` (270 x 360 px),
the camera as for the strip but higher (``--anim-elevation``, -25 deg). GIF: Pillow (a
matplotlib dependency), one shared palette; MP4: imageio-ffmpeg (without it, ``--mp4``
says so and is skipped). With ``--walking`` each frame
draws the measured DCM xi (blue dot, its last second as a blue trail), the reference DCM
xi_ref (white ring) and the commanded CoP (red dot: the VRP command projected onto the
support polygon), all on the floor and drawn over the robot, besides the footstep boxes and
the push arrow; standing: the CoM (orange) and its floor point. Without either flag, an MP4
is written to DIR/NAME.mp4 when imageio-ffmpeg is installed, as before.

Rendering needs an OpenGL backend: MUJOCO_GL if set, else EGL, then OSMesa, each tried
in a subprocess first. With none, the script prints one line and exits 0. On a headless
Debian machine without a GPU, ``apt-get install libosmesa6`` gives OSMesa.

The frames are drawn by :mod:`experiments.render_frames`, the files written by
:mod:`experiments.render_media`.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys

import numpy as np

from experiments.render_frames import BLUE, ORANGE, RED, WHITE, annotate_frame, render_frames
from experiments.render_frames import scene_option  # noqa: F401 (re-exported)
from experiments.render_media import gif_frame_time, save_gif, save_mp4, save_strip
from experiments.robot_args import add_robot_args, load

NO_GL = "skipping rendering: no OpenGL backend (set MUJOCO_GL=egl or osmesa)"

_PROBE = """
import mujoco
m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom type="sphere" size="0.1"/></worldbody></mujoco>')
d = mujoco.MjData(m)
r = mujoco.Renderer(m, 16, 16)
mujoco.mj_forward(m, d)
r.update_scene(d)
r.render()
r.close()
"""


def pick_gl_backend(timeout: float = 120.0) -> str | None:
    """First backend of (MUJOCO_GL if set, else egl, osmesa) that renders a frame in a
    subprocess; None if none does. Must run before mujoco is imported here."""
    env_choice = os.environ.get("MUJOCO_GL")
    candidates = [env_choice] if env_choice else ["egl", "osmesa"]
    for backend in candidates:
        env = dict(os.environ, MUJOCO_GL=backend)
        if backend in ("egl", "osmesa"):
            env["PYOPENGL_PLATFORM"] = backend
        try:
            r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, timeout=timeout)
        except (subprocess.TimeoutExpired, OSError):
            continue
        if r.returncode == 0:
            return backend
    return None


def simulate(impulse: float, direction_deg: float, push_start: float, duration: float, t_end: float, k_xi: float,
             robot="toro"):
    """One push; returns (Robot, t (n+1,), qpos (n+1, nq), fallen (n+1,) bool, Push).

    Row k is the state after k physics steps (row 0: the standing keyframe)."""
    import jax
    import jax.numpy as jnp
    from mujoco import mjx

    from dcmjax.sim.common import Push
    from dcmjax.robots import load_robot
    from dcmjax.sim.mjx_humanoid import controller, standing_params
    from dcmjax.sim.mjx_walk_tsc import standing_data
    from dcmjax.wbc.kinematics import fall_detected, push_wrench

    h = load_robot(robot)
    push = Push(np.deg2rad(direction_deg), float(impulse), float(push_start), float(duration))
    n_steps = int(round(t_end / float(h.mj.opt.timestep)))

    def run():
        d0 = standing_data(h)
        dtype = d0.qpos.dtype
        params = jax.tree_util.tree_map(lambda a: jnp.asarray(a, dtype), standing_params(h, k_xi=k_xi, push=push))

        def body(carry, _):
            d, fallen = carry
            tau, _ = controller(h, params, d)
            xfrc = push_wrench(h, params.push, d.time, d.xfrc_applied.shape[0], dtype)
            d_next = mjx.step(h.mx, d.replace(ctrl=tau, xfrc_applied=xfrc))
            freeze = fallen | fall_detected(h, d_next, params.pelvis_min, params.tilt_max)
            # a fallen robot keeps its last state before the fall (as rollout does); time runs on
            d_new = jax.tree_util.tree_map(lambda a, o: jnp.where(freeze, o, a), d_next, d)
            d_new = d_new.replace(time=d_next.time)
            return (d_new, freeze), (d_next.time, d_new.qpos, freeze)

        _, (t, q, f) = jax.lax.scan(body, (d0, jnp.asarray(False)), None, length=n_steps)
        return (jnp.concatenate([d0.time[None], t]), jnp.concatenate([d0.qpos[None], q]),
                jnp.concatenate([jnp.zeros(1, bool), f]))

    t, q, f = jax.jit(run)()
    return h, np.asarray(t, float), np.asarray(q, float), np.asarray(f), push


def simulate_walking(impulse: float, direction_deg: float, push_time: float, duration: float, window: float,
                     k_xi: float, t_ss: float, t_ds: float, n_steps: int = 8, push_step: int = 3, robot="toro",
                     strategy: str = "ankle+step"):
    """One push on the walking humanoid under ``strategy`` (ankle, ankle+step or
    ankle+step+timing); returns (Humanoid, t, qpos, fallen, Push, xi_ref (n, 3), xi (n, 3),
    footsteps (n, n_steps+2, 3), planned footsteps, cop (n, 2), single-support duration (n,)).

    Row k is tick k (world frame, m): ``xi`` the measured DCM, ``xi_ref`` the generator's
    reference, ``cop`` the commanded CoP (``vrp_cmd`` projected onto the support polygon)."""
    import jax
    import jax.numpy as jnp

    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.sim.common import Push, check_push_setting
    from dcmjax.robots import load_robot

    from dcmjax.sweep import STRATEGIES

    if strategy not in STRATEGIES:
        raise ValueError(f"strategy: one of {sorted(STRATEGIES)}, got {strategy!r}")
    v = STRATEGIES[strategy]
    h = load_robot(robot)
    d0, feet, params = W.walk_setup(h, n_steps, 0.15 if h.name == "toro" else None, t_ss, t_ds, k_xi=k_xi,
                                    stepping=min(v, 1.0))
    timed = v > 1.5
    params = params._replace(gen=params.gen._replace(timing=1.0 if timed else 0.0))
    check_push_setting(feet, push_step, push_time, t_ss, duration, window)
    gait = params.gen.gait
    t_push = gait.single_support_start(push_step) + push_time
    push = Push(np.deg2rad(direction_deg), float(impulse), t_push, float(duration))
    n_ticks = int(round((t_push + window) / float(h.mj.opt.timestep))) + 1
    _, tr = jax.jit(lambda p, fs: W.rollout(h, p, fs, n_ticks, d0, record=True, timed=timed))(
        params._replace(push=push), jnp.asarray(feet, d0.qpos.dtype))
    tr = jax.tree_util.tree_map(np.asarray, tr)
    return (h, tr.t.astype(float), tr.qpos.astype(float), tr.fallen, push, tr.xi_ref, tr.xi, tr.footsteps, feet,
            tr.cop.astype(float), tr.ss_duration.astype(float))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", default=os.path.join("out", "render"), help="output folder (default out/render)")
    ap.add_argument("--impulse", type=float, default=25.0, help="push impulse [N s]")
    ap.add_argument("--direction", type=float, default=180.0, help="push direction [deg], 0 = forward (+x)")
    ap.add_argument("--push-duration", type=float, default=0.1, help="[s]")
    ap.add_argument("--push-start", type=float, default=0.2, help="[s] of standing before the push")
    ap.add_argument("--window", type=float, default=1.5, help="[s] shown after the push start")
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--k-xi", type=float, default=3.0, help="DCM gain [1/s]")
    add_robot_args(ap)
    ap.add_argument("--size", type=int, nargs=2, default=(400, 300), metavar=("H", "W"), help="frame size [px]")
    ap.add_argument("--azimuth", type=float, default=None, help="camera azimuth [deg] (default: direction + 90)")
    ap.add_argument("--elevation", type=float, default=-10.0, help="camera elevation [deg]")
    ap.add_argument("--distance", type=float, default=3.0, help="camera distance [m]")
    ap.add_argument("--gif", metavar="FILE", help="also write an animation of the push as an animated GIF")
    ap.add_argument("--mp4", metavar="FILE", help="also write the animation as MP4 (needs imageio-ffmpeg)")
    ap.add_argument("--clip", type=float, nargs=2, default=(-0.5, 2.5), metavar=("FROM", "TO"),
                    help="animation span [s] relative to the push start")
    ap.add_argument("--fps", type=int, default=15,
                    help="animation frame rate, real time (a GIF frame lasts whole centiseconds: 15 gives 14.3)")
    ap.add_argument("--anim-size", type=int, nargs=2, default=(270, 360), metavar=("H", "W"),
                    help="animation frame size [px]")
    ap.add_argument("--anim-elevation", type=float, default=-25.0,
                    help="camera elevation of the animation [deg] (higher than the strip's: the floor marks show)")
    ap.add_argument("--walking", action="store_true", help="push the walking robot (DCM generator) instead")
    ap.add_argument("--push-time", type=float, default=0.05, help="--walking: push start into the single support [s]")
    ap.add_argument("--t-ss", type=float, default=0.5, help="--walking: T_SS [s]")
    ap.add_argument("--t-ds", type=float, default=0.1, help="--walking: T_DS [s]")
    ap.add_argument("--strategy", default="ankle+step", choices=["ankle", "ankle+step", "ankle+step+timing"],
                    help="--walking: the recovery strategy (default ankle+step)")
    a = ap.parse_args(argv)
    if not a.clip[1] > a.clip[0]:
        ap.error("--clip: TO must exceed FROM")

    backend = pick_gl_backend()
    if backend is None:
        print(NO_GL)
        return 0
    os.environ["MUJOCO_GL"] = backend  # before mujoco is first imported
    if backend in ("egl", "osmesa"):
        os.environ.setdefault("PYOPENGL_PLATFORM", backend)
    os.makedirs(a.out, exist_ok=True)
    try:
        robot = load(a)
    except ValueError as e:
        raise SystemExit(f"error: {e}")

    azimuth = (a.direction + 90.0) % 360.0 if a.azimuth is None else a.azimuth
    view = dict(size=tuple(a.size), azimuth=azimuth, elevation=a.elevation, distance=a.distance)
    fdir = np.array([np.cos(np.deg2rad(a.direction)), np.sin(np.deg2rad(a.direction))])
    if a.walking:
        anim = a.gif or a.mp4
        h, t, qpos, fallen, push, xi_ref, xi, steps, planned, cop, t_ss_now = simulate_walking(
            a.impulse, a.direction, a.push_time, a.push_duration, max(a.window, a.clip[1]) if anim else a.window,
            a.k_xi, a.t_ss, a.t_ds, robot=robot, strategy=a.strategy)
        t0 = float(push.start)
        lookat = np.concatenate([xi_ref[:, :2], np.full((len(t), 1), 0.8 * robot.defaults["com_height"])], axis=1)
        extra = lambda ks: dict(lookat=lookat[ks], footsteps=steps[ks], planned=planned)
        err = np.linalg.norm((xi - xi_ref)[:, :2], axis=1)
        timed = a.strategy == "ankle+step+timing"
        caption = lambda ks, coms: [(f"DCM err. {100 * e:.1f} cm, T_SS {t_ss_now[k]:.2f} s" if timed
                                     else f"DCM error {100 * e:.1f} cm") for e, k in zip(err[ks], ks)]
        name, what = "walk_push", "walked on"
        legend = "white dashed: reference DCM (camera follows it); orange: CoM; boxes: footsteps (orange: adjusted)"
        where = (f"{a.push_time:g} s into the right stance of step 3, T_SS/T_DS = {a.t_ss:g}/{a.t_ds:g} s, "
                 f"{a.strategy}")
    else:
        t_end = a.push_start + max(a.window, a.clip[1] if (a.gif or a.mp4) else 0.0) + 1e-9
        h, t, qpos, fallen, push = simulate(a.impulse, a.direction, a.push_start, a.push_duration, t_end, a.k_xi,
                                            robot=robot)
        t0 = a.push_start
        import mujoco

        d = mujoco.MjData(h.mj)
        d.qpos[:] = qpos[0]
        mujoco.mj_forward(h.mj, d)
        feet = d.geom_xpos[h.sole_geoms]
        ref = np.array([feet[:, 0].mean(), feet[:, 1].mean(), 0.8 * h.defaults["com_height"]])
        extra = lambda ks: dict(lookat=ref)
        # CoM displacement along the push [m]
        caption = lambda ks, coms: [f"CoM {100 * o:+.1f} cm" for o in (coms[:, :2] - ref[:2]) @ fdir]
        name, what = "push", "stood"
        legend = "white dashed: standing point; orange: CoM (offset along the push below each time)"
        where = "standing"
    dt = float(t[1] - t[0])
    idx = lambda tt: int(np.clip(round((tt - t[0]) / dt), 0, len(t) - 1))

    rel = np.linspace(0.0, a.window, a.frames)
    ks = [idx(t0 + r) for r in rel]
    frames, marks, coms, _ = render_frames(h, qpos[ks], t[ks], push, **view, **extra(ks))
    if fallen[-1]:
        k_fall = int(np.argmax(fallen))
        outcome = f"fell at t = {t[k_fall] - t0:+.2f} s"
    else:
        outcome = what
    title = (f"push {a.impulse:g} N s at {a.direction:g} deg ({a.push_duration:g} s on the pelvis, red arrow; {where}); "
             f"{outcome}\n{legend}; MUJOCO_GL={backend}")
    name = name if robot.name == "toro" else f"{name}_{robot.name}"
    strip = os.path.join(a.out, f"{name}_strip.png")
    save_strip(strip, frames, marks, rel, caption(ks, coms), title, fallen[ks])
    print(f"{outcome}; wrote {strip} (MUJOCO_GL={backend})")

    mp4 = a.mp4
    if not (a.gif or a.mp4):  # as before: an MP4 next to the strip where imageio-ffmpeg is installed
        try:
            import imageio_ffmpeg  # noqa: F401
        except ImportError:
            print(f"no imageio-ffmpeg: skipping {name}.mp4")
            return 0
        mp4 = os.path.join(a.out, f"{name}.mp4")
    images = animation(a, h, t, qpos, fallen, push, t0, extra, view, idx,
                       (xi, xi_ref, cop) if a.walking else None)
    for path, fmt in ((a.gif, "GIF"), (mp4, "MP4")):
        if not path:
            continue
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        if fmt == "GIF":
            save_gif(path, images, gif_frame_time(a.fps))
        elif not save_mp4(path, images, 1.0 / gif_frame_time(a.fps)):
            print(f"no imageio-ffmpeg: skipping {path} (pip install imageio-ffmpeg)")
            continue
        print(f"wrote {path}: {len(images)} frames of {images[0].width} x {images[0].height} px at "
              f"{1.0 / gif_frame_time(a.fps):.3g} fps, "
              f"{os.path.getsize(path) / 1e6:.2f} MB")
    return 0


def animation(a, h, t, qpos, fallen, push, t0, extra, view, idx, walk):
    """The annotated frames (PIL images) over ``a.clip``; ``walk`` = (xi, xi_ref, cop) traces or None."""
    t_lo = max(t0 + a.clip[0], float(t[0]))
    times = np.arange(t_lo, min(t0 + a.clip[1], float(t[-1])) + 1e-9, gif_frame_time(a.fps))  # real time
    ks = np.array([idx(tt) for tt in times])
    anim_view = dict(view, size=tuple(a.anim_size), elevation=a.anim_elevation)
    points = None
    if walk is not None:
        xi, xi_ref, cop = walk
        z = h.ground
        trail = max(1, int(round(0.02 / float(t[1] - t[0]))))  # a trail point every 20 ms
        floor = lambda xy: np.concatenate([xy, np.full((len(xy), 1), z)], axis=1)
        points = [np.concatenate([floor(xi[k:k + 1, :2]), floor(xi_ref[k:k + 1, :2]), floor(cop[k:k + 1]),
                                  floor(xi[max(0, k - 50 * trail):k + 1:trail, :2])]) for k in ks]
    frames, marks, _, pixels = render_frames(h, qpos[ks], t[ks], push, **anim_view, **extra(list(ks)),
                                             points=points)
    fdir_name = {0: "forward", 90: "left", 180: "backward", 270: "right"}.get(int(round(a.direction)) % 360,
                                                                          f"at {a.direction:g} deg")
    images = []
    for i, k in enumerate(ks):
        tr = float(t[k]) - t0
        pushing = push.start - 1e-4 <= t[k] < push.start + push.duration - 1e-4
        head = f"t = {tr:+.2f} s" + (f"  push {a.impulse:g} N s {fdir_name}" if pushing else "")
        if fallen[k]:
            head += "  (fallen, frozen)"
        if walk is not None:
            px = pixels[i]
            err = 100 * np.linalg.norm(xi[k, :2] - xi_ref[k, :2])
            head += f"  DCM error {err:.1f} cm"
            img = annotate_frame(frames[i], head,
                                 [("DCM", BLUE), ("DCM ref", WHITE), ("CoP cmd", RED), ("adjusted step", ORANGE)],
                                 dots=[(px[2], RED), (px[0], BLUE)], rings=[(px[1], WHITE)],
                                 trails=[(px[3:], BLUE)])
        else:
            mk = marks[i]
            img = annotate_frame(frames[i], head, [("CoM", ORANGE), ("standing point", WHITE)],
                                 dots=[(mk[2], ORANGE)], rings=[(mk[0], WHITE)], trails=[(mk[2:], ORANGE)])
        images.append(img)
    return images

if __name__ == "__main__":
    sys.exit(main())
