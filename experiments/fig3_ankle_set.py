"""Time evolution of the ankle sets over one step (the paper's Fig. 3).

    python -m experiments.fig3_ankle_set --out out/fig3

For a straight walk with T_SS/T_DS = 0.6/0.2 s (as in the paper's figure) draws, in three
columns (single support of step i, the following double support, the single support of
step i+1), at several instants coloured by time:

* top row: the VRP set V_ankle(t): the virtual foot placed around the planned VRP in single
  support, and in double support the interpolation of eq. (16),
  (1 - s) (v_i + R_i V) (+) s (v_{i+1} + R_{i+1} V), s = t_DS / T_DS;
* bottom row: the DCM set Xi_ankle(t) = xi_plan(t) + Xi~_ankle(t) (eqs. (15), (20)),
  from ``dcmjax.ankle_set`` and ``dcmjax.dcm_at``;

with the real feet (19 x 9.5 cm outlines), the virtual feet (dotted) and the planned DCM
path. Prints the distance (Hausdorff, via support functions) between the sets just before
and just after each phase boundary: eq. (21) makes Xi_ankle continuous from the end of DS
to the start of the next SS, while it jumps from SS to DS. Saves DIR/fig3_ankle_set.png.
"""

from __future__ import annotations

import argparse
import os

import numpy as np

REAL_FOOT = (0.19, 0.095)


def support_distance(p, q, n_dir=720):
    """Hausdorff distance of the convex hulls of two point sets (max |h_P(u) - h_Q(u)|)."""
    ang = np.linspace(0, 2 * np.pi, n_dir, endpoint=False)
    u = np.stack([np.cos(ang), np.sin(ang)], 1)
    return float(np.max(np.abs((np.asarray(p) @ u.T).max(0) - (np.asarray(q) @ u.T).max(0))))


def hull(points):
    """Convex hull (counter-clockwise) of a small point set, for drawing."""
    pts = sorted(set(map(tuple, np.round(np.asarray(points), 12))))
    if len(pts) < 3:
        return np.asarray(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lo, up = [], []
    for p in pts:
        while len(lo) >= 2 and cross(lo[-2], lo[-1], p) <= 0:
            lo.pop()
        lo.append(p)
    for p in reversed(pts):
        while len(up) >= 2 and cross(up[-2], up[-1], p) <= 0:
            up.pop()
        up.append(p)
    return np.asarray(lo[:-1] + up[:-1])


def compute(t_ss=0.6, t_ds=0.2, step=3, n_steps=6, step_length=0.15, n_inst=6):
    import jax.numpy as jnp

    import dcmjax as d

    gait = d.Gait(t_ss=t_ss, t_ds=t_ds)
    foot = d.FootShape.rectangle(0.10, 0.06)
    feet = d.straight_walk(n_steps, step_length)
    plan = d.plan_dcm(jnp.asarray(feet), gait)
    V = np.asarray(foot.vertices)
    w = np.asarray(plan.vrp_waypoints)[:, :2]
    t0 = gait.single_support_start(step)
    eps = 1e-4
    phases = [  # (name, t_begin, t_end, stance feet shown)
        (f"single support of step {step} (stance p{step})", t0, t0 + t_ss, [step]),
        (f"double support {step} -> {step + 1}", t0 + t_ss, t0 + t_ss + t_ds, [step, step + 1]),
        (f"single support of step {step + 1} (stance p{step + 1})", t0 + t_ss + t_ds, t0 + 2 * t_ss + t_ds, [step + 1]),
    ]

    def rot(yaw):
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([[c, -s], [s, c]])

    def vrp_set(t):
        ds = d.dcm_at(plan, gait, jnp.asarray(t))
        k = int(ds.step)
        i = int(np.clip(k, 1, len(feet) - 2))
        if int(ds.kind) == d.dcm.SINGLE:
            return w[i] + V @ rot(feet[i, 2]).T
        s = float(np.clip(float(ds.local_time) / t_ds, 0, 1))
        a = (1 - s) * (w[i] + V @ rot(feet[i, 2]).T)
        b = s * (w[i + 1] + V @ rot(feet[i + 1, 2]).T)
        return hull((a[:, None, :] + b[None, :, :]).reshape(-1, 2))

    def dcm_set(t):
        xi = np.asarray(d.dcm_at(plan, gait, jnp.asarray(t)).xi)[:2]
        return hull(np.asarray(d.ankle_set(plan, gait, foot, jnp.asarray(t))) + xi)

    out = []
    for name, ta, tb, stance in phases:
        ts = np.linspace(ta, tb - eps, n_inst)
        out.append(dict(name=name, t=ts, ta=ta, tb=tb, stance=stance,
                        vrp=[vrp_set(t) for t in ts], dcm=[dcm_set(t) for t in ts]))
    tt = np.arange(t0 - 0.3, t0 + 2 * t_ss + t_ds + 0.3, 0.002)
    xi_path = np.array([np.asarray(d.dcm_at(plan, gait, jnp.asarray(t)).xi)[:2] for t in tt])
    vrp_path = np.array([np.asarray(d.dcm_at(plan, gait, jnp.asarray(t)).vrp)[:2] for t in tt])
    # jumps at the phase boundaries
    jumps = {}
    for label, tbnd in (("SS -> DS", t0 + t_ss), ("DS -> next SS", t0 + t_ss + t_ds)):
        jumps[label] = dict(
            xi=support_distance(dcm_set(tbnd - eps), dcm_set(tbnd + eps)),
            vrp=support_distance(vrp_set(tbnd - eps), vrp_set(tbnd + eps)),
            area_before=_area(dcm_set(tbnd - eps)), area_after=_area(dcm_set(tbnd + eps)))
    return dict(gait=gait, feet=feet, V=V, w=w, phases=out, tt=tt, xi_path=xi_path, vrp_path=vrp_path,
                jumps=jumps, t_range=(t0, t0 + 2 * t_ss + t_ds), eps=eps)


def _area(p):
    p = np.asarray(p)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


def draw(path, r):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    feet, V = r["feet"], r["V"]
    real = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * np.array(REAL_FOOT) / 2
    cmap = plt.get_cmap("viridis")
    norm = matplotlib.colors.Normalize(*r["t_range"])
    fig, axes = plt.subplots(2, 3, figsize=(15, 8.0))
    tt, xp, vp = r["tt"], r["xi_path"], r["vrp_path"]
    for col, ph in enumerate(r["phases"]):
        for row, key in enumerate(("vrp", "dcm")):
            ax = axes[row, col]
            for k, f in enumerate(feet):
                if abs(f[0] - np.mean([feet[s, 0] for s in ph["stance"]])) > 0.35:
                    continue
                on = k in ph["stance"]
                ax.add_patch(Polygon(real + f[:2], closed=True, fill=on, fc="0.9", ec="0.2" if on else "0.65",
                                     lw=1.2 if on else 0.8, ls="-" if on else "--", zorder=1))
                ax.add_patch(Polygon(V + f[:2], closed=True, fill=False, ec="0.4", lw=0.6, ls=":", zorder=1))
                ax.text(f[0], f[1] + (0.058 if f[1] > 0 else -0.07), f"p{k}", ha="center", fontsize=8, color="0.3",
                        clip_on=True)
            sel = (tt >= ph["ta"]) & (tt <= ph["tb"])
            ax.plot(xp[:, 0], xp[:, 1], color="0.7", lw=0.8, zorder=2)
            ax.plot(xp[sel, 0], xp[sel, 1], color="tab:red", lw=1.8, zorder=4,
                    label=r"$\xi_{plan}$ (this phase)")
            ax.plot(vp[sel, 0], vp[sel, 1], color="tab:green", lw=1.5, zorder=4, label=r"$v_{plan}$ (this phase)")
            for t, poly in zip(ph["t"], ph[key]):
                c = cmap(norm(t))
                ax.add_patch(Polygon(poly, closed=True, fc=(*c[:3], 0.10), ec=c, lw=1.4, zorder=3))
            if col > 0:  # the previous phase's last set, to show the jump (SS->DS) or continuity (DS->SS)
                prev = r["phases"][col - 1][key][-1]
                ax.add_patch(Polygon(prev, closed=True, fill=False, ec="k", lw=1.3, ls="--", zorder=6,
                                     label="last set of the previous phase"))
            if key == "dcm":
                xs = np.array([np.interp(t, tt, xp[:, 0]) for t in ph["t"]])
                ys = np.array([np.interp(t, tt, xp[:, 1]) for t in ph["t"]])
                ax.scatter(xs, ys, c=[cmap(norm(t)) for t in ph["t"]], s=14, zorder=5, edgecolors="k", linewidths=0.3)
            xc = np.mean([feet[s, 0] for s in ph["stance"]])
            ax.set_xlim(xc - 0.2, xc + 0.2)
            ax.set_ylim(-0.17, 0.17)
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(ph["name"] + f"\nt = {ph['ta']:.2f} .. {ph['tb']:.2f} s", fontsize=10)
            if row == 1:
                ax.set_xlabel("x [m]")
            if col == 0:
                ax.set_ylabel(("VRP set $V_{ankle}(t)$" if key == "vrp" else r"DCM set $\Xi_{ankle}(t)$") + "\ny [m]")
    h, lab = axes[1, 1].get_legend_handles_labels()
    h.append(Polygon(V, closed=True, fc=(0.2, 0.5, 0.5, 0.1), ec=cmap(0.5)))
    lab.append("set at an instant (colour: t; V_ankle is constant in SS, so its polygons coincide)")
    h.append(Polygon(V, closed=True, fc="0.9", ec="0.2"))
    lab.append("stance foot(s), real outline; dotted: virtual foot; dashed grey: other feet")
    fig.legend(h, lab, loc="lower center", ncol=3, fontsize=8, frameon=False, bbox_to_anchor=(0.45, -0.04))
    sm = matplotlib.cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, ax=axes, shrink=0.8, label="t [s]", pad=0.015)
    g = r["gait"]
    j = r["jumps"]
    fig.suptitle(f"Ankle sets over one step, T_SS/T_DS = {float(g.t_ss):.1f}/{float(g.t_ds):.1f} s, virtual foot 10 x 6 cm "
                 f"(grey: real foot 19 x 9.5 cm).  Jump of $\\Xi_{{ankle}}$: SS->DS {100 * j['SS -> DS']['xi']:.1f} cm, "
                 f"DS->SS {100 * j['DS -> next SS']['xi']:.2f} cm", fontsize=11)
    fig.savefig(path, dpi=115, bbox_inches="tight")
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/fig3")
    ap.add_argument("--t-ss", type=float, default=0.6)
    ap.add_argument("--t-ds", type=float, default=0.2)
    ap.add_argument("--step", type=int, default=3, help="walking step whose SS starts the figure")
    ap.add_argument("--instants", type=int, default=6, help="polygons drawn per phase")
    a = ap.parse_args(argv)
    r = compute(t_ss=a.t_ss, t_ds=a.t_ds, step=a.step, n_inst=a.instants)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "fig3_ankle_set.png")
    draw(path, r)
    print(f"T_SS/T_DS = {a.t_ss}/{a.t_ds} s, step {a.step}; set change across a boundary (+-{r['eps'] * 1e3:.1f} ms, "
          "Hausdorff distance):")
    for label, v in r["jumps"].items():
        print(f"  {label:14s} Xi_ankle {100 * v['xi']:6.2f} cm (area {1e4 * v['area_before']:.1f} -> "
              f"{1e4 * v['area_after']:.1f} cm^2), V_ankle {100 * v['vrp']:6.2f} cm")
    for ph in r["phases"]:
        areas = [1e4 * _area(p) for p in ph["dcm"]]
        print(f"  {ph['name']}: Xi_ankle area {areas[0]:.1f} -> {areas[-1]:.1f} cm^2")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
