"""One push recovered with step-timing adaptation (issue 12), in the style of Fig. 2: the
step-duration change next to the footstep change.

    python -m experiments.fig_step_timing --out out/fig_step_timing

The paper's Fig. 5 setting on the LIP (T_SS/T_DS 0.5/0.1 s, virtual foot 10 x 6 cm, step
limits +-0.20 m): a forward push 0.05 s into the right-stance single support of step 3,
run with ankle + stepping (the footstep hits the 0.20 m limit and the robot falls) and with
ankle + stepping + timing (:mod:`dcmjax.timing`: the remaining single support is shortened
so that the limited step suffices). Saves DIR/fig_step_timing.png and prints the numbers.
"""

from __future__ import annotations

import argparse
import os

import numpy as np


def run(impulse=40.0, direction_deg=0.0, push_step=3, push_time=0.05, n_steps=10, settle=3.0):
    import jax
    import jax.numpy as jnp

    import dcmjax as d
    from dcmjax.sim import Push, lip_default_params, lip_rollout
    from dcmjax.sim.lip import strategy_params

    params = lip_default_params()
    gait = params.gen.gait
    feet = jnp.asarray(d.straight_walk(n_steps))
    t_push = gait.single_support_start(push_step) + push_time
    n_ticks = int(round((t_push + settle) / float(params.dt)))

    def one(v):
        push = Push(jnp.deg2rad(direction_deg), impulse, t_push, 0.1)
        return lip_rollout(strategy_params(params, v), feet, push, n_ticks, record=True, timed=True)[0]

    res = jax.jit(jax.vmap(one))(jnp.asarray([1.0, 2.0]))  # ankle+step, ankle+step+timing
    res = jax.tree_util.tree_map(np.asarray, res)
    return params, np.asarray(feet), t_push, res


def jax_free(res, k):
    """Run k of the batched result (NumPy leaves)."""
    import jax

    return jax.tree_util.tree_map(lambda a: a[k], res)


def summary(params, feet, t_push, res, push_step=3):
    """Numbers of the figure: per run, recovered, the pushed step's single support [s], where
    its footstep went (stance frame) and when it landed."""
    out = []
    gait = params.gen.gait
    for k, name in enumerate(("ankle+step", "ankle+step+timing")):
        r = jax_free(res, k)
        tr = r.trajectory
        ss = (tr.step == push_step) & (tr.kind == 1)
        t_ss = float(tr.ss_duration[ss][-1])
        last = np.nonzero(ss)[0][-1]
        step_x = float(tr.footsteps[last, push_step + 1, 0] - feet[push_step, 0])
        out.append(dict(strategy=name, recovered=bool(r.recovered), t_ss=t_ss,
                        touchdown_s=float(tr.t[last]) + float(params.dt) - gait.single_support_start(push_step),
                        step_x=step_x, t_fall=float(r.t_fall)))
    return out


def draw(path, params, feet, t_push, res, push_step=3, impulse=40.0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dcmjax.plot import save_figure
    from matplotlib.patches import Polygon

    import dcmjax as d

    gait = params.gen.gait
    t_ss0 = gait.single_support_start(push_step)
    rs = [jax_free(res, k) for k in range(2)]
    names = ("ankle + stepping", "ankle + stepping + timing")
    colors = ("tab:orange", "tab:green")
    fig = plt.figure(figsize=(13, 9.5))
    gs = fig.add_gridspec(3, 2, height_ratios=[1.2, 1, 1])
    # --- top view
    ax = fig.add_subplot(gs[0, :])
    real = np.asarray(d.FootShape.rectangle(0.19, 0.095).vertices)
    for f in feet:
        ax.add_patch(Polygon(real + f[:2], closed=True, fill=False, ec="0.6", ls="--", lw=0.8))
    for r, c, name in zip(rs, colors, names):
        tr = r.trajectory
        k_end = len(tr.t) - 1 if r.recovered else int(np.searchsorted(tr.t, r.t_fall))
        final = tr.footsteps[min(k_end, len(tr.t) - 1)]
        for j, f in enumerate(final):
            if np.linalg.norm(f[:2] - feet[j, :2]) > 1e-4 and tr.t[0] <= r.t_fall:
                ax.add_patch(Polygon(real + f[:2], closed=True, fill=True, alpha=0.25, fc=c, ec=c, lw=1.2))
        xi = tr.xi[: k_end + 1]
        ax.plot(xi[:, 0], xi[:, 1], color=c, lw=1.2, label=rf"$\xi$, {name}" + ("" if r.recovered else " (falls)"))
    # the stance foot's reachable region for the pushed step
    st = feet[push_step]
    lim = params.gen.limits
    ax.add_patch(Polygon(np.array([[st[0] - lim.max_dx, st[1] + 0.18], [st[0] + lim.max_dx, st[1] + 0.18],
                                   [st[0] + lim.max_dx, st[1] + 0.35], [st[0] - lim.max_dx, st[1] + 0.35]]),
                         closed=True, fill=False, ec="tab:red", ls=":", lw=1.0, label="step limits (step 3)"))
    xr = rs[1].trajectory.xi_ref
    ax.plot(xr[:, 0], xr[:, 1], color="tab:blue", lw=0.8, label=r"$\xi_{ref}$ (timing)")
    ax.set_aspect("equal")
    ax.set_xlim(feet[0, 0] - 0.15, feet[-1, 0] + 0.2)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"Top view, a {impulse:g} N s push 0.05 s into the single support of step {push_step}: planned "
                 "footsteps dashed, moved ones filled", fontsize=10)
    ax.legend(fontsize=7, loc="lower right", ncol=2)
    # --- the pushed step: duration and footstep
    window = (t_ss0 - 0.15, t_ss0 + 1.4)
    a1 = fig.add_subplot(gs[1, 0])
    a2 = fig.add_subplot(gs[1, 1])
    for r, c, name in zip(rs, colors, names):
        tr = r.trajectory
        m = (tr.t >= window[0]) & (tr.t <= window[1]) & (tr.t <= r.t_fall)
        a1.plot(tr.t[m], np.where(tr.kind[m] == 1, tr.ss_duration[m], np.nan), color=c, lw=1.6, label=name)
        # the adjustable footstep in single support, relative to the stance foot (x)
        i = np.clip(tr.step[m], 1, len(feet) - 2)
        px = tr.footsteps[m][np.arange(m.sum()), i + 1, 0] - tr.footsteps[m][np.arange(m.sum()), i, 0]
        a2.plot(tr.t[m], np.where(tr.kind[m] == 1, px, np.nan), color=c, lw=1.6, label=name)
    a1.axhline(float(gait.t_ss), color="0.5", ls="--", lw=0.8, label="planned T_SS")
    a1.axhline(float(params.gen.timing_limits.min_ss), color="tab:red", ls=":", lw=0.8, label="min T_SS")
    a1.set_ylabel("T_SS of the current step [s]")
    a2.axhline(float(lim.max_dx), color="tab:red", ls=":", lw=0.8, label="step limit 0.20 m")
    a2.axhline(0.15, color="0.5", ls="--", lw=0.8, label="planned step 0.15 m")
    a2.set_ylabel("next footstep - stance foot, x [m]")
    for a in (a1, a2):
        a.axvspan(t_push, t_push + 0.1, color="tab:red", alpha=0.15, label="push")
        a.set_xlim(*window)
        a.set_xlabel("t [s] (single support only)")
        a.legend(fontsize=7, loc="lower left")
    a1.set_title("step duration change")
    a2.set_title("footstep change")
    # --- DCM x and the gait phases
    a3 = fig.add_subplot(gs[2, :])
    for r, c, name in zip(rs, colors, names):
        tr = r.trajectory
        m = (tr.t >= window[0]) & (tr.t <= window[1] + 0.6) & (tr.t <= r.t_fall)
        a3.plot(tr.t[m], tr.xi[m, 0], color=c, lw=1.2, label=rf"$\xi_x$, {name}")
        a3.plot(tr.t[m], tr.cop[m, 0], color=c, lw=0.6, ls="--")
        ds = tr.kind[m] != 1
        y0 = 0.01 if c == colors[0] else 0.05
        a3.fill_between(tr.t[m], y0, y0 + 0.035, where=ds, color=c, alpha=0.7, lw=0,
                        transform=a3.get_xaxis_transform())
    a3.axvspan(t_push, t_push + 0.1, color="tab:red", alpha=0.15)
    a3.set_xlim(window[0], window[1] + 0.6)
    a3.set_xlabel("t [s] (bars at the bottom: the double supports of each run; dashed: CoP)")
    a3.set_ylabel("x [m]")
    a3.legend(fontsize=7, loc="upper left")
    s = summary(params, feet, t_push, res, push_step)
    save_figure(fig, path, f"Step-timing adaptation on the LIP (T_SS/T_DS 0.5/0.1 s): ankle + stepping "
                f"{'recovers' if s[0]['recovered'] else 'falls'} (step {s[0]['step_x']:.2f} m in "
                f"{s[0]['t_ss']:.2f} s); with timing it {'recovers' if s[1]['recovered'] else 'falls'} "
                f"(step {s[1]['step_x']:.2f} m in {s[1]['t_ss']:.2f} s)", dpi=110, rect=(0, 0, 1, 0.96))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="out/fig_step_timing")
    ap.add_argument("--impulse", type=float, default=40.0, help="push impulse [N s]")
    ap.add_argument("--direction", type=float, default=0.0, help="push direction [deg], 0 forward, 90 left")
    a = ap.parse_args(argv)
    params, feet, t_push, res = run(impulse=a.impulse, direction_deg=a.direction)
    os.makedirs(a.out, exist_ok=True)
    path = os.path.join(a.out, "fig_step_timing.png")
    draw(path, params, feet, t_push, res, impulse=a.impulse)
    for row in summary(params, feet, t_push, res):
        print(f"{row['strategy']:>18}: recovered {row['recovered']}, step 3 single support {row['t_ss']:.3f} s "
              f"(touchdown {row['touchdown_s']:.3f} s after lift-off), next footstep {row['step_x']:.3f} m ahead")
    print(f"wrote {path}")
    return params, feet, t_push, res


if __name__ == "__main__":
    main()
