"""The frames of a push rendering: MuJoCo offscreen frames of recorded states (free camera,
footstep boxes, push arrow; world points projected to pixels) and the 2-D marks and text
drawn over an animation frame. Used by :mod:`experiments.render_push`."""

from __future__ import annotations

import numpy as np


def _project(cam, points, size):
    """Pixel coordinates (n, 2) (column, row) of world points (n, 3) in a rendered frame."""
    hgt, wid = size
    pos, fwd, up = (np.asarray(v, float) for v in (cam.pos, cam.forward, cam.up))
    right = np.cross(fwd, up)
    v = np.atleast_2d(points) - pos
    depth = v @ fwd
    half_h = 0.5 * (cam.frustum_top - cam.frustum_bottom)
    half_w = cam.frustum_width if cam.frustum_width > 0 else half_h * wid / hgt
    x = cam.frustum_near * (v @ right) / depth - cam.frustum_center
    y = cam.frustum_near * (v @ up) / depth - 0.5 * (cam.frustum_top + cam.frustum_bottom)
    return np.stack([0.5 * wid * (1 + x / half_w), 0.5 * hgt * (1 - y / half_h)], axis=1)


def _add_box(scn, pos, yaw, half, rgba):
    import mujoco

    if scn.ngeom >= scn.maxgeom:
        return
    c, s = np.cos(yaw), np.sin(yaw)
    mat = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    mujoco.mjv_initGeom(scn.geoms[scn.ngeom], mujoco.mjtGeom.mjGEOM_BOX, np.asarray(half, float),
                        np.asarray(pos, float), mat.ravel(), np.asarray(rgba, np.float32))
    scn.ngeom += 1


def scene_option(m):
    """MuJoCo's default geom groups (0-2), or every group where the robot has hardly any
    visible geom there (a mesh-free model such as the shared G1: its collision primitives,
    group 3, are then all there is to see)."""
    import mujoco

    opt = mujoco.MjvOption()
    on_robot = (m.geom_bodyid != 0) & (m.geom_rgba[:, 3] > 0)
    if int(np.sum(on_robot & (m.geom_group < 3))) < 8:
        opt.geomgroup[:] = 1
    return opt


def render_frames(h, qpos_list, times, push, size, azimuth, elevation, distance, lookat, footsteps=None,
                  planned=None, points=None):
    """Render one RGB frame (H, W, 3) per qpos; the push arrow is drawn while it acts.

    lookat: (3,) or one (3,) per frame (a following camera). footsteps: optional
    (frames, n, 3) footsteps to draw as flat boxes (orange where they differ from
    ``planned`` (n, 3), grey otherwise). points: optional, per frame an (m, 3) array of
    world points to project into that frame.
    Returns (frames, marks, coms, pixels): marks[i] = pixel positions (4, 2) of the
    look-at point on the floor, the look-at point at CoM height, the CoM, the CoM on the
    floor; coms the CoM world positions (n, 3); pixels[i] the (m, 2) pixel positions
    (column, row) of points[i] (None without ``points``)."""
    import mujoco

    m = h.mj
    d = mujoco.MjData(m)
    renderer = mujoco.Renderer(m, height=size[0], width=size[1])
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance, cam.azimuth, cam.elevation = distance, azimuth, elevation
    fdir = np.array([np.cos(push.direction), np.sin(push.direction), 0.0])
    lookats = np.broadcast_to(np.asarray(lookat, float), (len(qpos_list), 3))
    frames, marks, coms, pixels = [], [], [], []
    opt = scene_option(m)
    for i, (q, t) in enumerate(zip(qpos_list, times)):
        lookat = lookats[i]
        cam.lookat[:] = lookat
        d.qpos[:] = q
        d.qvel[:] = 0.0
        mujoco.mj_forward(m, d)
        renderer.update_scene(d, camera=cam, scene_option=opt)
        scn = renderer.scene
        if footsteps is not None:
            for f, f0 in zip(footsteps[i], planned):
                moved = np.linalg.norm(f[:2] - f0[:2]) > 5e-3
                _add_box(scn, (f[0], f[1], h.ground + 0.001), f[2], (*h.sole_half[0], 0.001),
                         (1.0, 0.55, 0.0, 0.8) if moved else (0.6, 0.6, 0.6, 0.6))
        if push.start - 1e-4 <= t < push.start + push.duration - 1e-4 and scn.ngeom < scn.maxgeom:
            tip = d.xipos[h.root]
            g = scn.geoms[scn.ngeom]
            mujoco.mjv_initGeom(g, mujoco.mjtGeom.mjGEOM_ARROW, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
                                np.array([0.9, 0.1, 0.1, 1.0], np.float32))
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_ARROW, 0.05, tip - 0.6 * fdir, tip - 0.12 * fdir)
            scn.ngeom += 1
        frames.append(renderer.render().copy())
        com = d.subtree_com[h.root].copy()
        pts = np.array([[lookat[0], lookat[1], 0.0], [lookat[0], lookat[1], com[2]], com, [com[0], com[1], 0.0]])
        marks.append(_project(scn.camera[0], pts, size))
        coms.append(com)
        pixels.append(None if points is None else _project(scn.camera[0], np.asarray(points[i], float), size))
    renderer.close()
    return frames, marks, np.array(coms), pixels



BLUE, WHITE, RED, ORANGE = (40, 110, 255), (255, 255, 255), (235, 30, 30), (255, 140, 0)


def _font(px):
    from PIL import ImageFont

    try:
        return ImageFont.load_default(size=px)  # FreeType (Pillow >= 10.1)
    except TypeError:
        return ImageFont.load_default()


def annotate_frame(img, header, legend, dots=(), trails=(), rings=()):
    """One animation frame: ``img`` (H, W, 3) uint8 with text and 2-D marks drawn over it.

    header: text at the top left; legend: [(text, rgb), ...] along the bottom; dots/rings:
    [((col, row), rgb), ...] filled / open circles; trails: [((m, 2) pixels, rgb), ...]
    polylines. Returns a PIL RGB image."""
    from PIL import Image, ImageDraw

    im = Image.fromarray(np.ascontiguousarray(img))
    dr = ImageDraw.Draw(im)
    hgt = im.height
    r = max(3, hgt // 54)
    for px, rgb in trails:
        px = np.asarray(px, float)
        px = px[np.all(np.isfinite(px), axis=1)]
        if len(px) > 1:
            dr.line([tuple(q) for q in px], fill=rgb, width=max(1, r // 2))
    for (x, y), rgb in rings:
        dr.ellipse([x - r - 1, y - r - 1, x + r + 1, y + r + 1], outline=rgb, width=2)
    for (x, y), rgb in dots:
        dr.ellipse([x - r, y - r, x + r, y + r], fill=rgb, outline=(0, 0, 0))
    f = _font(max(9, hgt // 20))
    dr.text((4, 3), header, fill=WHITE, font=f, stroke_width=1, stroke_fill=(0, 0, 0))
    x = 4
    y = hgt - max(9, hgt // 20) - 5
    for text, rgb in legend:
        dr.text((x, y), text, fill=rgb, font=f, stroke_width=1, stroke_fill=(0, 0, 0))
        x += dr.textlength(text, font=f) + 8
    return im
