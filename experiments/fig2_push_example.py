"""A push while walking (the paper's Fig. 2): plan a 10-step walk, push in single support,
and draw how the DCM error splits into the ankle part and the stepping part.

    python -m experiments.fig2_push_example --out out/fig2

Runs the LIP simulator (dcmjax.sim.lip) with the generator in the loop and saves
DIR/fig2_push_example.png.
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def run(t_ss=0.6, t_ds=0.2, push_step=3, push_time=0.27, impulse=22.0, direction_deg=60.0, n_steps=10):
    import jax
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import LipParams, Push, lip_rollout

    gait = d.Gait(t_ss=t_ss, t_ds=t_ds)
    params = LipParams(gen=d.GeneratorParams(gait=gait, foot=d.FootShape.rectangle(0.10, 0.06)))
    feet = jnp.asarray(d.straight_walk(n_steps))
    t_push = gait.single_support_start(push_step) + push_time
    T = float(d.walk_duration(gait, len(feet))) + 1.0
    push = Push(np.deg2rad(direction_deg), impulse, t_push, 0.1)
    res, _ = jax.jit(lambda: lip_rollout(params, feet, push, int(T / 1e-3), record=True))()
    return params, feet, t_push, res


def draw(path, params, feet, t_push, res):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dcmjax.plot import save_figure
    from matplotlib.patches import Polygon

    import dcmjax as d

    tr = res.trajectory
    t = np.asarray(tr.t)
    final_feet = np.asarray(tr.footsteps[-1])
    k_show = int(np.argmax(np.linalg.norm(np.asarray(tr.xi_error_step), axis=1)))  # largest stepping part
    fig = plt.figure(figsize=(13, 8.5))
    gs = fig.add_gridspec(2, 2, height_ratios=[1.25, 1])
    ax = fig.add_subplot(gs[0, :])
    real = np.asarray(d.FootShape.rectangle(0.19, 0.095).vertices)
    virt = np.asarray(params.gen.foot.vertices)
    for k, f in enumerate(np.asarray(feet)):
        rot = d.polygon.rotation(f[2])
        ax.add_patch(Polygon(real @ np.asarray(rot).T + f[:2], closed=True, fill=False, ec="0.6", ls="--", lw=0.8))
    for k, f in enumerate(final_feet):
        moved = np.linalg.norm(f[:2] - np.asarray(feet)[k, :2]) > 1e-4
        rot = np.asarray(d.polygon.rotation(f[2]))
        ax.add_patch(Polygon(real @ rot.T + f[:2], closed=True, fill=moved, alpha=0.25 if moved else 1,
                             fc="tab:orange", ec="tab:orange" if moved else "0.3", lw=1.2))
        ax.add_patch(Polygon(virt @ rot.T + f[:2], closed=True, fill=False, ec="0.3", lw=0.6, ls=":"))
    xi, xr = np.asarray(tr.xi), np.asarray(tr.xi_ref)
    ax.plot(xr[:, 0], xr[:, 1], color="tab:blue", lw=1.2, label=r"$\xi_{ref}$ (adapted)")
    ax.plot(xi[:, 0], xi[:, 1], color="tab:red", lw=1.0, label=r"$\xi$ measured")
    ax.plot(np.asarray(tr.cop)[:, 0], np.asarray(tr.cop)[:, 1], color="tab:green", lw=0.7, label="CoP (VRP, capped)")
    plan0 = d.plan_dcm(feet, params.gen.gait)
    tt = np.arange(0, t[-1], 0.005)
    import jax

    xi_plan = np.asarray(jax.vmap(lambda s: d.dcm_at.raw(plan0, params.gen.gait, s).xi)(tt))
    ax.plot(xi_plan[:, 0], xi_plan[:, 1], color="0.5", lw=0.8, ls="--", label=r"$\xi_{plan}$")
    # the split at the instant with the largest stepping part
    e, ea, es = (np.asarray(v[k_show]) for v in (tr.xi_error, tr.xi_error_ankle, tr.xi_error_step))
    base = xi[k_show, :2] - e
    ax.annotate("", base + ea, base, arrowprops=dict(arrowstyle="->", color="tab:purple", lw=1.5))
    ax.annotate("", base + e, base + ea, arrowprops=dict(arrowstyle="->", color="k", lw=1.5))
    ax.plot(*base, "o", color="tab:blue", ms=4)
    ax.text(*(base + ea / 2), r" $\tilde\xi_{ankle}$", color="tab:purple")
    ax.text(*(base + ea + (e - ea) / 2), r" $\tilde\xi_{step}$", color="k")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("Top view: planned (dashed) and adjusted (orange) footsteps")
    ax.legend(fontsize=7, loc="lower right")
    for i, (lab, col) in enumerate((("x", 0), ("y", 1))):
        a2 = fig.add_subplot(gs[1, i])
        a2.plot(t, xi[:, col], "tab:red", lw=1, label=r"$\xi$")
        a2.plot(t, xr[:, col], "tab:blue", lw=1, label=r"$\xi_{ref}$")
        a2.plot(t, np.asarray(tr.cop)[:, col], "tab:green", lw=0.7, label="CoP")
        a2.plot(tt, xi_plan[:, col], color="0.5", ls="--", lw=0.8, label=r"$\xi_{plan}$")
        a2.axvspan(t_push, t_push + 0.1, color="tab:red", alpha=0.15, label="push")
        ds = np.asarray(tr.kind) != 1
        a2.fill_between(t, 0, 1, where=ds, color="0.85", alpha=0.6, transform=a2.get_xaxis_transform(), lw=0)
        a2.set_ylabel(f"{lab} [m]")
        a2.set_xlabel("t [s] (grey: double support)")
        a2.legend(fontsize=7, ncol=5, loc="upper left")
    save_figure(fig, path, f"Push recovery while walking (LIP, T_SS/T_DS = {float(params.gen.gait.t_ss)}/"
                f"{float(params.gen.gait.t_ds)} s): recovered = {bool(res.recovered)}", dpi=120)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/fig2")
    ap.add_argument("--impulse", type=float, default=22.0, help="push impulse [N s]")
    ap.add_argument("--direction", type=float, default=60.0, help="push direction [deg], 0 forward, 90 left")
    a = ap.parse_args(argv)
    params, feet, t_push, res = run(impulse=a.impulse, direction_deg=a.direction)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "fig2_push_example.png")
    draw(path, params, feet, t_push, res)
    moved = np.nonzero(np.asarray(res.footstep_change) > 1e-4)[0]
    print(f"recovered: {bool(res.recovered)}; footsteps moved: {list(moved)} by "
          f"{np.round(np.asarray(res.footstep_change)[moved], 3).tolist()} m; max DCM error "
          f"{float(res.max_xi_error):.3f} m")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
