"""Two large pushes while walking forward (the paper's Fig. 4): a 12-step walk along +x
(step length 0.15 m, T_SS/T_DS = 0.7/0.2 s) is pushed backward twice, a few steps apart,
hard enough to stop the forward motion for a moment; the generator recovers with the
ankle strategy and by adjusting footsteps.

    python -m experiments.fig4_two_pushes --out out/fig4                  # LIP
    python -m experiments.fig4_two_pushes --backend mjx --out out/fig4    # MJX humanoid (CPU: ~1 min)

LIP: ``lip_rollout`` takes one ``Push``; the two pushes are simulated by running the
rollout up to the tick where the second push starts (with the first push), then
continuing from the returned state (``state0``/``k0``) with the second push. MJX: one
rollout of the walking humanoid (:mod:`dcmjax.sim.mjx_walk_tsc`) with both pushes in one
``Push`` of (2,) fields, on the pelvis; "landed" footsteps are the measured foot sites in
the double support after each touchdown. Saves DIR/fig4_two_pushes.png (LIP) or
DIR/fig4_two_pushes_mjx.png and prints a summary.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

from experiments.robot_args import add_robot_args, load


def make_pushes(gait, feet, push_steps, push_time, impulses, direction_deg, duration, settle):
    """One ``Push`` per entry of ``push_steps``, ``push_time`` s into that step's single
    support; ValueError (naming the field) unless each lies in a right-stance single
    support of ``feet`` and the second starts after the first has ended."""
    from dcmjax.sim import Push
    from dcmjax.sim.common import check_push_setting

    if len(push_steps) != 2 or len(impulses) != 2:
        raise ValueError(f"steps, impulses: two of each, got {list(push_steps)} and {list(impulses)}")
    for s in push_steps:
        try:
            check_push_setting(feet, s, push_time, float(gait.t_ss), duration, settle)
        except ValueError as e:
            raise ValueError(f"steps {list(push_steps)}: {e}") from None
    t_push = [gait.single_support_start(s) + push_time for s in push_steps]
    if t_push[1] < t_push[0] + duration:
        raise ValueError("steps: the second push must start after the first one has ended")
    return [Push(np.deg2rad(direction_deg), imp, tp, duration) for imp, tp in zip(impulses, t_push)]


def run(t_ss=0.7, t_ds=0.2, step_length=0.15, n_steps=12, push_steps=(3, 7), push_time=0.2,
        impulses=(30.0, 30.0), direction_deg=180.0, duration=0.1, settle=1.5):
    """Returns (params, feet, pushes, res, trace, final state); ``trace`` is the Trace of
    the whole walk (both segments concatenated), ``res`` the combined RolloutResult."""
    import jax
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import LipParams, lip_rollout

    gait = d.Gait(t_ss=t_ss, t_ds=t_ds)
    params = LipParams(gen=d.GeneratorParams(gait=gait, foot=d.FootShape.rectangle(0.10, 0.06)))
    feet = jnp.asarray(d.straight_walk(n_steps, step_length))
    dt = float(params.dt)
    pushes = make_pushes(gait, np.asarray(feet), push_steps, push_time, impulses, direction_deg, duration, settle)
    n_total = int(round((float(d.walk_duration(gait, len(feet))) + settle) / dt))
    k2 = int(round(float(pushes[1].start) / dt))

    @jax.jit
    def both():
        r1, s1 = lip_rollout(params, feet, pushes[0], k2, record=True)
        r2, s2 = lip_rollout(params, feet, pushes[1], n_total - k2, record=True, state0=s1, k0=k2)
        return r1, r2, s2

    r1, r2, s2 = both()
    trace = jax.tree_util.tree_map(lambda a, b: np.concatenate([np.asarray(a), np.asarray(b)]),
                                   r1.trajectory, r2.trajectory)
    res = r2._replace(max_xi_error=jnp.maximum(r1.max_xi_error, r2.max_xi_error),
                      t_fall=jnp.where(jnp.isfinite(r1.t_fall), r1.t_fall, r2.t_fall), trajectory=trace)
    return params, feet, pushes, res, trace, s2


def run_mjx(t_ss=0.7, t_ds=0.2, step_length=0.15, n_steps=12, push_steps=(3, 7), push_time=0.2,
            impulses=(30.0, 30.0), direction_deg=180.0, duration=0.1, settle=1.5, robot="toro"):
    """:func:`run` on the walking MJX humanoid; the same return values (``res`` as a
    ``RolloutResult``, the final state as a namespace with the landed ``feet``)."""
    from types import SimpleNamespace

    import jax
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import Push
    from dcmjax.sim import mjx_walk_tsc as W
    from dcmjax.robots import load_robot

    h = load_robot(robot)
    d0, feet, params = W.walk_setup(h, n_steps, step_length, t_ss, t_ds)
    dtype = d0.qpos.dtype
    gait = params.gen.gait
    pushes = make_pushes(gait, np.asarray(feet), push_steps, push_time, impulses, direction_deg, duration, settle)
    both = Push(*(jnp.asarray([getattr(p, f) for p in pushes], dtype) for f in Push._fields))
    params = params._replace(push=both)
    n_total = int(round((float(d.walk_duration(gait, len(feet))) + settle) / float(h.mj.opt.timestep)))
    res, tr = jax.jit(lambda p, fs: W.rollout(h, p, fs, n_total, d0, record=True))(params, jnp.asarray(feet, dtype))
    tr = jax.tree_util.tree_map(np.asarray, tr)
    landed, _ = W.landed_footsteps(tr, gait, len(feet) - 1)
    return params, feet, pushes, W.as_lip_result(res, feet, tr), tr, SimpleNamespace(feet=landed)


def analyse(params, feet, pushes, res, tr, st, eps=1e-4):
    """Per-push numbers and the check "was the error left after the second push corrected
    by the ankle alone in a later double support?". Error-driven stepping is on while the
    stepping part of the DCM error (outside the ankle set of the virtual foot) exceeds
    ``eps``; footstep changes outside those ticks are re-clips of the plan to the step
    limits (max_dx), which the generator applies at each new stance."""
    gait = params.gen.gait
    t = np.asarray(tr.t)
    b = float(gait.b)
    vx = (np.asarray(tr.xi)[:, 0] - np.asarray(tr.com)[:, 0]) / b
    err = np.linalg.norm(np.asarray(tr.xi_error)[:, :2], axis=1)
    err_ankle = np.linalg.norm(np.asarray(tr.xi_error_ankle)[:, :2], axis=1)
    err_step = np.linalg.norm(np.asarray(tr.xi_error_step)[:, :2], axis=1)
    stepping = err_step > eps
    fs = np.asarray(tr.footsteps)[:, :, :2]
    moved_tick = np.r_[False, np.any(np.abs(np.diff(fs, axis=0)) > 1e-6, axis=(1, 2))]
    kind = np.asarray(tr.kind)
    ds = kind != 1
    out = []
    t_ends = [float(p.start) for p in pushes[1:]] + [t[-1] + 1]
    for p, t_next in zip(pushes, t_ends):
        m = (t >= float(p.start)) & (t < t_next)
        i_min = np.argmin(np.where(m, vx, np.inf))
        s = m & stepping
        out.append(dict(t=float(p.start), impulse=float(p.impulse), vx_before=float(vx[np.searchsorted(t, p.start) - 1]),
                        vx_min=float(vx[i_min]), t_vx_min=float(t[i_min]), max_err=float(err[m].max()),
                        max_err_step=float(err_step[m].max()),
                        stepping=(float(t[s][0]), float(t[s][-1])) if s.any() else None))
    p2 = pushes[-1]
    after = t >= float(p2.start)
    s = after & stepping
    i_adj = int(np.flatnonzero(s)[-1]) if s.any() else int(np.searchsorted(t, p2.start + p2.duration))
    # the first double support after the last error-driven adjustment
    m = (np.arange(len(t)) > i_adj) & ds
    a = int(np.flatnonzero(m)[0])
    z = a + int(np.argmin(m[a:])) - 1 if not m[a:].all() else len(t) - 1
    ankle_only = not stepping[i_adj + 1:].any()
    below = np.flatnonzero((np.arange(len(t)) > a) & (err < 1e-3))
    ankle_ds = dict(t0=float(t[a]), t1=float(t[z]), err_adj=float(err[i_adj]), err0=float(err[a]),
                    err1=float(err[z]), ankle_only=bool(ankle_only),
                    t_below_1mm=float(t[below[0]]) if below.size else None,
                    clips_after=int(np.count_nonzero(np.diff(np.flatnonzero(moved_tick[i_adj + 1:])) > 1))
                    + int(moved_tick[i_adj + 1:].any()))
    return dict(pushes=out, vx=vx, err=err, err_ankle=err_ankle, err_step=err_step,
                t_adj=float(t[i_adj]), ankle_ds=ankle_ds)


def draw(path, params, feet, pushes, res, tr, st, info, model="LIP"):
    import matplotlib

    matplotlib.use("Agg")
    import jax
    import matplotlib.pyplot as plt

    from dcmjax.plot import save_figure

    import dcmjax as d

    gait = params.gen.gait
    t = np.asarray(tr.t)
    xi, xr, cop = np.asarray(tr.xi), np.asarray(tr.xi_ref), np.asarray(tr.cop)
    plan0 = d.plan_dcm(feet, gait)
    xi_plan = np.asarray(jax.vmap(lambda s: d.dcm_at.raw(plan0, gait, s).xi)(t))
    feet_plan = np.asarray(feet)
    feet_land = np.asarray(st.feet)
    n = len(feet_plan) - 1
    t_start, t_step, t_ss = float(gait.t_start), float(gait.t_step), float(gait.t_ss)
    # footstep k (k = 2..n) touches down at the end of the single support of step k-1
    t_td = np.array([t_start + (k - 2) * t_step + t_ss for k in range(2, n + 1)])
    fs = np.asarray(tr.footsteps)
    step = np.asarray(tr.step)
    nxt = np.clip(step + 1, 0, n)
    in_ss = np.asarray(tr.kind) == 1
    target = np.where(in_ss[:, None], fs[np.arange(len(t)), nxt, :2], np.nan)  # adjusted target of the swing foot
    target_plan = np.where(in_ss[:, None], feet_plan[nxt, :2], np.nan)
    vx = info["vx"]
    ds = np.asarray(tr.kind) != 1

    fig, axes = plt.subplots(4, 1, figsize=(13, 14), sharex=True,
                             gridspec_kw=dict(height_ratios=[1.6, 0.75, 0.75, 1.1]))
    ax, av, ae, ay = axes
    ad = info["ankle_ds"]
    for a in axes:
        a.fill_between(t, 0, 1, where=ds, color="0.88", transform=a.get_xaxis_transform(), lw=0)
        for j, p in enumerate(pushes):
            a.axvspan(float(p.start), float(p.start + p.duration), color="tab:red", alpha=0.25, lw=0,
                      label="push" if j == 0 else None)
        if ad["ankle_only"]:
            a.axvspan(ad["t0"], ad["t1"], color="tab:green", alpha=0.22, lw=0,
                      label="DS after push 2: ankle only" if a is ae else None)
    for a, col in ((ax, 0), (ay, 1)):
        a.plot(t, xi_plan[:, col], color="0.45", ls="--", lw=0.9, label=r"$\xi_{plan}$")
        a.plot(t, xr[:, col], color="tab:blue", lw=1.2, label=r"$\xi_{ref}$ (adapted)")
        a.plot(t, xi[:, col], color="tab:red", lw=1.0, label=r"$\xi$ measured")
        a.plot(t, cop[:, col], color="tab:green", lw=0.8, label="VRP / CoP (capped)")
        a.plot(t, target_plan[:, col], color="tab:purple", ls=":", lw=1.0, label="swing target, planned")
        a.plot(t, target[:, col], color="tab:orange", lw=1.3, label="swing target, adjusted")
        a.plot(t_td, feet_plan[2:, col], "o", mfc="none", mec="tab:purple", ms=6, label="touchdown, planned")
        a.plot(t_td, feet_land[2:, col], "o", color="tab:orange", ms=4, label="touchdown, landed")
    ax.set_ylabel("x [m]")
    ay.set_ylabel("y [m]")
    for j, p in enumerate(info["pushes"]):
        ax.annotate(f"push {j + 1}: {p['impulse']:.0f} N s backward", (p["t"], xi[np.searchsorted(t, p["t"]), 0]),
                    xytext=(-10, 45), textcoords="offset points", ha="right", fontsize=8, color="tab:red",
                    arrowprops=dict(arrowstyle="->", color="tab:red", lw=0.8))
    ax.legend(fontsize=7.5, ncol=2, loc="lower right")
    ax.set_title("Sagittal (x): DCM, VRP and footsteps (markers at touchdowns)", fontsize=10)

    av.plot(t, vx, color="k", lw=1.0, label=r"$\dot x_{CoM}$")
    av.axhline(0.0, color="0.3", lw=0.6)
    av.axhline(float(feet_plan[3, 0] - feet_plan[2, 0]) / t_step, color="0.5", ls="--", lw=0.7,
               label="planned mean speed")
    for j, p in enumerate(info["pushes"]):
        av.plot(p["t_vx_min"], p["vx_min"], "v", color="tab:red", ms=6)
        av.annotate(f"{p['vx_min']:+.2f} m/s", (p["t_vx_min"], p["vx_min"]), xytext=(6, -4),
                    textcoords="offset points", fontsize=8, color="tab:red")
    av.margins(y=0.15)
    av.set_ylabel("CoM vel. x [m/s]")
    av.legend(fontsize=7.5, loc="lower right", ncol=3)

    ae.plot(t, 100 * info["err"], color="k", lw=1.0, label=r"$|\tilde\xi|$")
    ae.plot(t, 100 * info["err_ankle"], color="tab:purple", lw=0.8, ls="--", label=r"$|\tilde\xi_{ankle}|$")
    ae.plot(t, 100 * info["err_step"], color="tab:orange", lw=1.2, label=r"$|\tilde\xi_{step}|$ (drives stepping)")
    ae.set_ylabel("DCM error [cm]")
    ae.legend(fontsize=7.5, loc="upper right", ncol=4)

    ay.set_title("Lateral (y), same legend as x", fontsize=10)
    ay.set_xlabel("t [s]   (grey: double support, red: pushes)")
    if ad["ankle_only"]:
        note = (f"After push 2 the stepping part is last non-zero at t = {info['t_adj']:.2f} s; the error left "
                f"({100 * ad['err_adj']:.1f} cm, {100 * ad['err0']:.1f} cm at the next touchdown) is corrected by the ankle "
                f"alone: in the double support {ad['t0']:.2f}-{ad['t1']:.2f} s (green) it falls to {100 * ad['err1']:.2f} cm,"
                f"\nwith no further error-driven footstep change. The later footstep changes (orange jumps at each new stance) "
                f"re-clip the lagging plan to the {float(params.gen.limits.max_dx):.2f} m step limit.")
    else:
        note = (f"After push 2 the stepping part is last non-zero at t = {info['t_adj']:.2f} s, but it becomes non-zero "
                f"again later: the remaining error was NOT corrected by the ankle alone.")
    import textwrap

    note = "\n".join(textwrap.wrap(note.replace("\n", " "), 150))
    fig.text(0.5, 0.004, note, ha="center", va="bottom", fontsize=9, color="darkgreen" if ad["ankle_only"] else "darkred")
    save_figure(fig, path, f"Two backward pushes while walking ({model}, step {float(feet[3, 0] - feet[2, 0]):.3f} m, "
                f"T_SS/T_DS = {float(gait.t_ss)}/{float(gait.t_ds)} s): recovered = {bool(res.recovered)}, "
                f"max DCM error {100 * float(res.max_xi_error):.1f} cm", dpi=110, rect=(0, 0.045, 1, 1))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/fig4")
    ap.add_argument("--impulses", type=float, nargs=2, default=[30.0, 30.0], help="the two push impulses [N s]")
    ap.add_argument("--steps", type=int, nargs=2, default=[3, 7], help="the steps whose single support is pushed")
    ap.add_argument("--push-time", type=float, default=0.2, help="push start into the single support [s]")
    ap.add_argument("--direction", type=float, default=180.0, help="push direction [deg], 0 forward, 180 backward")
    ap.add_argument("--backend", choices=["lip", "mjx"], default="lip")
    add_robot_args(ap)
    a = ap.parse_args(argv)
    kw = {}
    try:
        if a.backend == "mjx":
            robot = load(a)
            kw = dict(robot=robot, step_length=0.15 if robot.name == "toro" else None)
        runner = run if a.backend == "lip" else run_mjx
        params, feet, pushes, res, tr, st = runner(push_steps=tuple(a.steps), push_time=a.push_time,
                                                   impulses=tuple(a.impulses), direction_deg=a.direction, **kw)
    except ValueError as e:
        raise SystemExit(f"error: {e}")
    info = analyse(params, feet, pushes, res, tr, st)
    os.makedirs(a.out, exist_ok=True)
    name = "fig4_two_pushes.png" if a.backend == "lip" else (
        "fig4_two_pushes_mjx.png" if kw["robot"].name == "toro" else f"fig4_two_pushes_mjx_{kw['robot'].name}.png")
    path = os.path.join(a.out, name)
    draw(path, params, feet, pushes, res, tr, st, info,
         model="LIP" if a.backend == "lip" else f"MJX humanoid ({kw['robot'].name})")
    for j, p in enumerate(info["pushes"]):
        st_txt = f"{p['stepping'][0]:.3f}-{p['stepping'][1]:.3f} s" if p["stepping"] else "none"
        print(f"push {j + 1}: {p['impulse']:.1f} N s at t = {p['t']:.2f} s (dir {a.direction:.0f} deg, 0.1 s): "
              f"CoM vx {p['vx_before']:+.3f} -> min {p['vx_min']:+.3f} m/s at t = {p['t_vx_min']:.2f} s; "
              f"max DCM error {100 * p['max_err']:.1f} cm (stepping part {100 * p['max_err_step']:.2f} cm, "
              f"error-driven stepping {st_txt})")
    moved = np.nonzero(np.asarray(res.footstep_change) > 1e-4)[0]
    print(f"recovered: {bool(res.recovered)}; footsteps moved: {[int(k) for k in moved]} by "
          f"{[round(float(v), 3) for v in np.asarray(res.footstep_change)[moved]]} m; max DCM error "
          f"{float(res.max_xi_error):.3f} m; final DCM error {float(res.final_xi_error):.4f} m")
    print("landed footstep x:", [round(float(v), 3) for v in np.asarray(st.feet)[2:, 0]])
    print("planned footstep x:", [round(float(v), 3) for v in np.asarray(feet)[2:, 0]])
    ad = info["ankle_ds"]
    print(f"after push 2: stepping part last non-zero at t = {info['t_adj']:.3f} s (error {100 * ad['err_adj']:.2f} cm); "
          f"next DS {ad['t0']:.2f}-{ad['t1']:.2f} s: error {100 * ad['err0']:.2f} -> {100 * ad['err1']:.2f} cm; "
          f"ankle alone afterwards: {ad['ankle_only']}; error < 1 mm "
          + (f"from t = {ad['t_below_1mm']:.2f} s" if ad["t_below_1mm"] is not None else "never in the run"))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
