"""Writes notebooks/01..03 (nbformat v4); with ``--execute``, also runs them and saves their outputs.

    python notebooks/make_notebooks.py             # the three .ipynb without outputs
    python notebooks/make_notebooks.py --execute   # ... executed at the CI settings, outputs saved in place

``--execute`` runs each notebook top to bottom as tests/test_notebooks.py does (nbclient, an IPython
kernel on this interpreter, ``DCMJAX_NOTEBOOK_SMALL=1``, ``DCMJAX_NOTEBOOK_OUT`` a temporary
folder, inline matplotlib) and writes the executed notebook over the generated one, so a notebook
viewer shows its figures (PNG outputs) and tables. It fails on the first cell error. Takes a few
minutes on a CPU (notebook 02 compiles a small MJX sweep). Cell ids are fixed (``c00``, ``c01``, ...)
so that regenerating gives a small diff.
"""

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

HERE = Path(__file__).resolve().parent
CELL_TIMEOUT_S = 600

SMALL_CELL = '''SMALL = True  # small settings for CI; set False for the full figures
import os

if os.environ.get("DCMJAX_NOTEBOOK_SMALL", "").strip():  # the notebook test sets DCMJAX_NOTEBOOK_SMALL=1
    SMALL = os.environ["DCMJAX_NOTEBOOK_SMALL"].strip().lower() not in ("0", "false", "no", "off")
print("SMALL =", SMALL)'''


def setup_cell(name, x64, extra=""):
    x64_lines = ('\njax.config.update("jax_enable_x64", True)  # ' + x64) if x64 else ""
    return f'''import pathlib
import sys
import time

# run from a checkout without `pip install -e .` too: put the repository root on the path
ROOT = pathlib.Path.cwd().parent if pathlib.Path.cwd().name == "notebooks" else pathlib.Path.cwd()
if (ROOT / "dcmjax").is_dir() and str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
# outputs (PNG, JSON, CSV); DCMJAX_NOTEBOOK_OUT moves them (the notebook test uses a temporary folder)
OUT = pathlib.Path(os.environ.get("DCMJAX_NOTEBOOK_OUT", ROOT / "out" / "notebooks")) / "{name}"
OUT.mkdir(parents=True, exist_ok=True)

import jax
{x64_lines}
import numpy as np
from IPython.display import Image, Markdown, display
{extra}
print("jax", jax.__version__, jax.devices(), "| outputs in", OUT)'''


def notebook(cells):
    nb = new_notebook()
    nb.cells = [new_markdown_cell(c[3:]) if c.startswith("md:") else new_code_cell(c) for c in cells]
    for k, cell in enumerate(nb.cells):
        cell.id = f"c{k:02d}"  # stable ids: regenerating changes only what changed
    nb.metadata = {
        "kernelspec": {"display_name": "Python 3", "language": "python", "name": "python3"},
        "language_info": {"name": "python"},
    }
    return nb


# ----------------------------------------------------------------------------------------------
NB1 = [
    SMALL_CELL,
    """md:# 01 - The DCM generator: plan, ankle set, step adjustment

**What you will see:** the DCM and VRP references of a 10-step walk (over time and from the top), the ankle set
with a DCM error split into its ankle and stepping parts (Fig. 3), a table checking that the remaining error lies on
the ankle set's boundary, a `vmap` map and the `grad` of the footstep adjustment, and a push while walking (Fig. 2).

The DCM walking method of Mesesan, Engelsberger and Ott (ICRA 2021) in `dcmjax`:

1. plan a walk (`dcmjax.plan_dcm`, eqs. (2), (5), (9)) and plot the DCM and VRP references over time and from the top;
2. the **ankle set** (eqs. (13)-(21)) in single and double support and the **step adjustment** for a DCM error
   (eqs. (11), (12), (22)-(26)) - the paper's Fig. 3;
3. the defining property of the adjustment: after moving the footstep by `dp` and re-planning, the remaining
   DCM error lies exactly **on the boundary** of the ankle set;
4. `jax.jit`, `jax.vmap` and `jax.grad` through the generator (the gradient of `dp` w.r.t. the virtual foot size);
5. a push while walking on the LIP simulator, the error split into its ankle and stepping parts (the paper's Fig. 2).

Everything runs on a CPU in well under a minute; `SMALL` only changes grid resolutions here.""",
    setup_cell("01_dcm_generator", "float64: the exactness checks below print ~1e-16",
               "import jax.numpy as jnp\nimport matplotlib.pyplot as plt\nfrom matplotlib.patches import Polygon\n\n"
               "import dcmjax as d\nfrom dcmjax import polygon"),
    """md:## 1. Plan a walk

`footsteps[0]` and `footsteps[1]` are the feet the robot stands on, `footsteps[1]` is the first stance foot (right).
The plan adds a start phase (`gait.t_start` = 1 s, the DCM leaves rest) and a stop at the end (see the README).""",
    """gait = d.Gait(t_ss=0.5, t_ds=0.1, com_height=0.9)  # b = sqrt(0.9 / 9.81) is derived
feet = d.straight_walk(10, step_length=0.15)  # (n+1, 3): x, y, yaw
plan = d.plan_dcm(feet, gait)  # backward recursion, eqs. (5), (9)
T = float(d.walk_duration(gait, len(feet)))
print(f"b = {float(gait.b):.4f} s; {len(feet)} footsteps; walk duration {T:.2f} s")
print("VRP waypoints w_k (x, y) [m]:")
print(np.round(np.asarray(plan.vrp_waypoints)[:, :2], 3))""",
    """dt_plot = 0.01 if SMALL else 0.002
ts = jnp.arange(0.0, T + 0.5, dt_plot)
ref = jax.jit(jax.vmap(lambda t: d.dcm_at(plan, gait, t)))(ts)  # one instant, vmapped over time
xi, vrp, ds = np.asarray(ref.xi), np.asarray(ref.vrp), np.asarray(ref.double_support)
real = np.asarray(d.FootShape.rectangle(0.19, 0.095).vertices)  # TORO's foot
virt = np.asarray(d.FootShape.rectangle(0.10, 0.06).vertices)  # the paper's virtual foot


def draw_feet(ax, footsteps, **kw):
    for f in np.asarray(footsteps):
        rot = np.asarray(polygon.rotation(f[2]))
        ax.add_patch(Polygon(real @ rot.T + f[:2], closed=True, fill=False, ec="0.4", lw=0.8, **kw))
        ax.add_patch(Polygon(virt @ rot.T + f[:2], closed=True, fill=False, ec="0.6", lw=0.6, ls=":"))


fig, ax = plt.subplots(1, 2, figsize=(12, 3.4))
for k, lab in enumerate("xy"):
    ax[k].plot(ts, xi[:, k], label=r"DCM $\\xi$")
    ax[k].plot(ts, vrp[:, k], label="VRP $v$")
    ax[k].fill_between(ts, 0, 1, where=ds, color="0.88", transform=ax[k].get_xaxis_transform(), lw=0)
    ax[k].set_xlabel("t [s] (grey: double support, start and stop)")
    ax[k].set_ylabel(f"{lab} [m]")
    ax[k].legend(fontsize=8)
fig.suptitle("DCM and VRP references over time")
fig.tight_layout()
plt.show()

fig, ax = plt.subplots(figsize=(12, 3.2))
draw_feet(ax, feet)
w = np.asarray(plan.vrp_waypoints)
ax.plot(vrp[:, 0], vrp[:, 1], color="tab:orange", lw=1, label="VRP")
ax.plot(w[:, 0], w[:, 1], "o", color="tab:orange", ms=4, label="VRP waypoints $w_k$")
ax.plot(xi[:, 0], xi[:, 1], color="tab:blue", lw=1.2, label=r"DCM $\\xi$")
ax.set_aspect("equal")
ax.set_xlabel("x [m]")
ax.set_ylabel("y [m]")
ax.set_title("Top view (solid: real foot 19 x 9.5 cm, dotted: virtual foot 10 x 6 cm)")
ax.legend(fontsize=8, loc="lower right")
plt.show()""",
    """md:## 2. Ankle set and step adjustment (Fig. 3)

The ankle set is the set of DCM errors that the ankle strategy alone (moving the VRP inside the *virtual* foot)
can remove by the end of the step: a scaled virtual foot in single support (eq. (15)), a zonotope (Minkowski sum
of two scaled feet) in double support (eq. (20)). `step_adjustment` projects the DCM error onto it: the part
inside is left to the ankle, the rest `xi~_step` moves the adjustable footstep (p_{i+1} in single support,
p_{i+2} in double support) by `dp = xi~_step / f_step` (eq. (22)).""",
    """foot = d.FootShape.rectangle(0.10, 0.06)  # the virtual foot
t3 = float(gait.t_start) + 2 * float(gait.t_step)  # start of step 3 (right stance)
times = {"single support, step 3": t3 + 0.25, "double support, step 3 -> 4": t3 + float(gait.t_ss) + 0.05}
err = jnp.array([-0.07, 0.04])  # a DCM error, as after a push backwards and to the left [m]

fig, axs = plt.subplots(1, 2, figsize=(11, 4.6))
for ax, (name, t) in zip(axs, times.items()):
    s = d.dcm_at(plan, gait, t)
    poly = np.asarray(d.ankle_set(plan, gait, foot, t))  # relative to xi_plan(t)
    adj = d.step_adjustment(plan, gait, foot, t, s.xi[:2] + err)
    ea, es = np.asarray(adj.xi_error_ankle), np.asarray(adj.xi_error_step)
    ax.add_patch(Polygon(poly, closed=True, fc="tab:purple", alpha=0.2, ec="tab:purple", label="ankle set"))
    ax.annotate("", ea, (0, 0), arrowprops=dict(arrowstyle="->", color="tab:purple", lw=1.8))
    ax.annotate("", np.asarray(err), ea, arrowprops=dict(arrowstyle="->", color="k", lw=1.8))
    ax.plot(*np.asarray(err), "x", color="tab:red", ms=8, label=r"DCM error $\\tilde\\xi$")
    ax.text(*(ea / 2), r"  $\\tilde\\xi_{ankle}$", color="tab:purple")
    ax.text(*((ea + np.asarray(err)) / 2), r"  $\\tilde\\xi_{step}$")
    ax.set_xlim(-0.09, 0.05)
    ax.set_ylim(-0.05, 0.06)
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x error [m]")
    ax.set_ylabel("y error [m]")
    ax.set_title(f"{name} (t = {t:.2f} s)", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    print(f"{name}: footstep {int(adj.index)} moves by dp = {np.round(np.asarray(adj.dp), 4)} m "
          f"(f_step = {float(adj.f_step):.4f}); ankle set has {len(poly)} vertices")
fig.suptitle("Ankle-correctable DCM error set and the split of a DCM error (relative to the planned DCM)")
fig.tight_layout()
plt.show()""",
    """md:## 3. The defining property

Move footstep `index` by `dp`, re-plan, and measure the DCM error again against the new plan: it is the ankle part,
which lies on the boundary of the ankle set (signed distance 0; the DCM is linear in the footsteps, so this holds
exactly, up to rounding). An error inside the ankle set gives `dp = 0` and stays inside (negative distance).""",
    """rows = []
for name, t in times.items():
    for e in (err, 0.2 * err):  # outside, inside the ankle set
        s = d.dcm_at(plan, gait, t)
        xi_meas = s.xi[:2] + e
        adj = d.step_adjustment(plan, gait, foot, t, xi_meas)
        moved = jnp.asarray(feet).at[adj.index, :2].add(adj.dp)
        new_plan = d.plan_dcm(moved, gait)
        rest = xi_meas - d.dcm_at(new_plan, gait, t).xi[:2]  # remaining DCM error after the adjustment
        sd = float(polygon.signed_distance(d.ankle_set(new_plan, gait, foot, t), rest))
        rows.append(f"| {name} | {np.round(np.asarray(e), 3)} | {np.linalg.norm(np.asarray(adj.dp)):.4f} "
                    f"| {sd:+.2e} | {float(jnp.max(jnp.abs(rest - adj.xi_error_ankle))):.1e} |")
        if abs(float(adj.dp[0])) > 0:
            assert abs(sd) < 1e-9, sd
display(Markdown("| phase | DCM error [m] | abs(dp) [m] | signed distance of the remaining error [m] | "
                 "max abs(remaining - xi~_ankle) [m] |\\n|---|---|---|---|---|\\n" + "\\n".join(rows)))""",
    """md:## 4. `jit`, `vmap` and `grad`

Every public function is jitted and pure, so it composes with JAX transformations: `vmap` over a grid of DCM
errors shows the dead zone of the stepping strategy (`dp = 0` on the ankle set), and `grad` gives the
sensitivity of the footstep adjustment to the virtual foot's length and width (the quantity
`dcmjax.tune` optimises through whole rollouts).""",
    """t_ss = times["single support, step 3"]
xi_plan = d.dcm_at(plan, gait, t_ss).xi[:2]


@jax.jit
def dp_of(xi_error, length=0.10, width=0.06):
    f = d.FootShape.rectangle(length, width)
    return d.step_adjustment(plan, gait, f, t_ss, xi_plan + xi_error).dp


dp_of(err).block_until_ready()  # compile
t0 = time.perf_counter()
for _ in range(100):
    dp_of(err).block_until_ready()
print(f"jit: one step adjustment takes {1e6 * (time.perf_counter() - t0) / 100:.0f} us per call (dispatch included)")

n_grid = 41 if SMALL else 161
g = np.linspace(-0.1, 0.1, n_grid)
E = jnp.asarray(np.stack(np.meshgrid(g, g), -1).reshape(-1, 2))
dp_grid = jax.vmap(dp_of)(E)  # n_grid^2 adjustments in one call
mag = np.linalg.norm(np.asarray(dp_grid), axis=1).reshape(n_grid, n_grid)
fig, ax = plt.subplots(figsize=(5.2, 4.4))
cs = ax.contourf(g, g, 100 * mag, levels=15, cmap="viridis")
fig.colorbar(cs, label="abs(dp) [cm]")
poly = np.asarray(d.ankle_set(plan, gait, foot, t_ss))
ax.add_patch(Polygon(poly, closed=True, fill=False, ec="w", lw=1.5, ls="--"))
ax.set_aspect("equal")
ax.set_xlabel("x error [m]")
ax.set_ylabel("y error [m]")
ax.set_title(f"vmap: footstep adjustment over {n_grid}x{n_grid} DCM errors\\n(dashed: ankle set, single support)",
             fontsize=10)
plt.show()""",
    """def dp_norm(length, width):
    return jnp.linalg.norm(dp_of(err, length, width))


L0, W0 = 0.10, 0.06
gL, gW = jax.grad(dp_norm, argnums=(0, 1))(L0, W0)
h = 1e-6
fdL = (dp_norm(L0 + h, W0) - dp_norm(L0 - h, W0)) / (2 * h)
fdW = (dp_norm(L0, W0 + h) - dp_norm(L0, W0 - h)) / (2 * h)
print(f"abs(dp) = {float(dp_norm(L0, W0)):.4f} m for a {100 * L0:.0f} x {100 * W0:.0f} cm virtual foot")
print(f"d abs(dp) / d length = {float(gL):+.4f} (central differences {float(fdL):+.4f})")
print(f"d abs(dp) / d width  = {float(gW):+.4f} (central differences {float(fdW):+.4f})")
assert np.allclose([gL, gW], [fdL, fdW], rtol=1e-4, atol=1e-8)

# vmap over foot sizes, with the gradient along: a larger virtual foot leaves more to the ankle
lengths = jnp.linspace(0.04, 0.18, 15 if SMALL else 57)
vals, grads = jax.vmap(jax.value_and_grad(dp_norm), in_axes=(0, None))(lengths, W0)
fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(100 * lengths, 100 * vals, "-o", ms=3, label="abs(dp) [cm]")
ax.plot(100 * lengths, grads, "-", label="d abs(dp) / d length [cm/cm]")
ax.axhline(0, color="0.6", lw=0.6)
ax.set_xlabel("virtual foot length [cm] (width 6 cm)")
ax.legend(fontsize=8)
plt.show()""",
    """md:## 5. A push while walking (Fig. 2)

`experiments.fig2_push_example` runs the LIP simulator with the generator in the loop (1 kHz): a 22 N s push at
60 deg in the single support of step 3. The figure shows the adjusted footsteps (orange) and, at the instant of
the largest stepping part, the split of the DCM error into `xi~_ankle` (purple) and `xi~_step` (black).""",
    """from experiments import fig2_push_example as fig2

t0 = time.perf_counter()
params, feet2, t_push, res = fig2.run()
path = OUT / "fig2_push_example.png"
fig2.draw(str(path), params, feet2, t_push, res)  # saves a PNG (switches matplotlib to Agg)
moved = np.nonzero(np.asarray(res.footstep_change) > 1e-4)[0]
print(f"recovered: {bool(res.recovered)}; footsteps moved: {moved.tolist()} by "
      f"{np.round(np.asarray(res.footstep_change)[moved], 3).tolist()} m; max DCM error {float(res.max_xi_error):.3f} m "
      f"({time.perf_counter() - t0:.1f} s)")
display(Image(filename=str(path)))""",
]

# ----------------------------------------------------------------------------------------------
NB2 = [
    SMALL_CELL,
    """md:# 02 - The push sweep (Fig. 5)

**What you will see:** the maximum recoverable push per direction on the LIP, ankle only vs ankle + stepping, as a
polar plot with the capturability bound and a table; then the full-body MJX humanoid standing (a table, and a polar
plot when there are 3 or more directions; the saved outputs are at the `SMALL` settings, 2 directions).

The maximum recoverable push per direction, ankle strategy alone vs ankle + stepping, measured by batched
rollouts: `experiments.fig5_polar_sweep.main(argv)` (the command line of the README, as a function that returns
the results document). A coarse impulse grid per (strategy, direction) is refined by bisection; every evaluated
cell is kept in `cells.jsonl`, so re-running a cell with the same options resumes instead of recomputing.

* **LIP** (`dcmjax.sim.lip`): the reduced-order walking simulator, the paper's setting (push 0.05 s into the
  right-stance single support of step 3, lasting 0.1 s). With `SMALL`: 8 directions, 8 N s grid, 4 N s resolution
  (about half a minute); full: 36 directions at 1 N s (a few minutes on 2 CPU cores).
* **MJX** (`dcmjax.sim.mjx_humanoid.MjxSweepBackend`, `--mjx-standing`): the full-body 76 kg humanoid,
  **standing** (ankle strategy only). With `SMALL`: 2 directions on a 40 N s grid at 20 N s resolution, 1.5 s
  after the push (a minute or two on a CPU, mostly compiling); full: 12 directions at 2 N s (meant for a GPU).
  The *walking* humanoid's sweep (`--backend mjx` without `--mjx-standing`, both strategies) is the README's
  Fig. 5 on MJX: about a minute on a GPU for 24 directions.""",
    setup_cell("02_push_sweep", None, "\nfrom dcmjax.plot import polar_plot\nfrom experiments import fig5_polar_sweep as fig5"),
    """def table(doc, with_bound=True):
    \"\"\"The results document as a Markdown table (maximum recoverable push [N s] per direction).\"\"\"
    strategies = list(doc["max_push_ns"])
    bound = doc["bound_ns"] if with_bound else None
    head = "| direction [deg] | " + " | ".join(strategies) + (" | ratio" if len(strategies) == 2 else "") + \\
        (" | LIP bound" if bound else "") + " |"
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    for k, deg in enumerate(doc["directions_deg"]):
        v = [doc["max_push_ns"][s][k] for s in strategies]
        cells = [f"{x:.0f}" + (" (sat.)" if doc["saturated"][s][k] else "") for s, x in zip(strategies, v)]
        if len(strategies) == 2:
            cells.append(f"{v[1] / v[0]:.2f}" if v[0] > 0 else "-")
        if bound:
            cells.append(f"{bound[k]:.1f}")
        lines.append(f"| {deg:g} | " + " | ".join(cells) + " |")
    return Markdown("\\n".join(lines))""",
    """md:## LIP backend: ankle only vs ankle + stepping""",
    """if SMALL:
    lip_args = ["--directions", "8", "--coarse-step", "8", "--resolution", "4", "--no-progress"]
else:
    lip_args = ["--directions", "36"]  # the README's Fig. 5
t0 = time.perf_counter()
lip = fig5.main(["--backend", "lip", "--out", str(OUT / "lip"), *lip_args])
print(f"LIP sweep: {time.perf_counter() - t0:.1f} s")
display(Image(filename=str(OUT / "lip" / "polar.png")))
display(table(lip))""",
    """md:The dashed curve is the analytic N-step capturability bound of the same LIP (`dcmjax.capture`), which no
controller on this model can beat (see the README's known issue about the double support). Stepping roughly
doubles the backward limit; forward gains are capped by the 0.20 m step limit; left pushes (the swing foot's
side, pushes come in right stance) recover more than right ones.""",
    """md:## MJX backend: the full-body humanoid standing""",
    """import contextlib
import io

try:
    with contextlib.redirect_stdout(io.StringIO()):  # mujoco.mjx prints a note where the optional warp is absent
        import mujoco.mjx  # noqa: F401

    have_mjx = True
except ImportError as e:
    have_mjx = False
    print(f"MJX sweep skipped: mujoco-mjx is not installed ({e})")

if SMALL:  # 2 directions, tiny grid: a minute or two on 2 CPU cores, mostly compiling the rollout
    mjx_args = ["--directions", "2", "--max-impulse", "80", "--coarse-step", "40", "--resolution", "20",
                "--settle", "1.5", "--chunk", "8", "--no-progress"]
else:  # 12 directions at 2 N s: meant for a GPU (tens of minutes on a CPU)
    mjx_args = ["--directions", "12", "--coarse-step", "8", "--resolution", "2", "--chunk", "256"]
mjx = None
if have_mjx:
    t0 = time.perf_counter()
    mjx = fig5.main(["--backend", "mjx", "--mjx-standing", "--strategies", "ankle", "--out", str(OUT / "mjx"),
                     *mjx_args])
    print(f"MJX sweep: {time.perf_counter() - t0:.1f} s")
    if len(mjx["directions_deg"]) >= 3:  # no LIP bound: that one is for the walking robot
        polar_plot(str(OUT / "mjx" / "polar_standing.png"), np.asarray(mjx["directions_deg"]),
                   {"ankle (standing)": np.asarray(mjx["max_push_ns"]["ankle"])},
                   title="Max recoverable push [N s], MJX humanoid standing")
        display(Image(filename=str(OUT / "mjx" / "polar_standing.png")))
    display(table(mjx, with_bound=False))""",
    """md:The MJX robot stands in double support on both real feet, the LIP walks and is pushed in single support on
one foot: the numbers are not the same experiment. The MJX ones include joint PD tracking, contact and the
whole-body dynamics, so they are the realistic side of the LIP's idealised ceiling. (With `--mjx-standing`,
`fig5_polar_sweep` writes no capturability bound: the walking LIP's does not apply to the standing robot.)""",
    """if mjx is not None:
    lip_dirs = np.asarray(lip["directions_deg"])
    rows = ["| direction [deg] | LIP walking, ankle only | MJX standing, ankle only |", "|---|---|---|"]
    for k, deg in enumerate(mjx["directions_deg"]):
        j = np.nonzero(np.isclose(lip_dirs, deg))[0]
        lv = f"{lip['max_push_ns']['ankle'][j[0]]:.0f}" if len(j) else "-"
        rows.append(f"| {deg:g} | {lv} | {mjx['max_push_ns']['ankle'][k]:.0f} |")
    display(Markdown("\\n".join(rows)))""",
]

# ----------------------------------------------------------------------------------------------
NB3 = [
    SMALL_CELL,
    """md:# 03 - Gradient-based tuning of the virtual foot and the DCM gain

**What you will see:** the loss and the parameters over the Adam steps (a table and a plot), then the push sweep
with the paper's and the tuned parameters on one polar plot, with a table (the saved outputs: `SMALL`, 3 steps).

`dcmjax.tune` differentiates through the LIP rollout (`lax.scan`, 1 kHz) with `jax.value_and_grad` and runs an optax
(Adam) loop over the virtual foot's length and width and the DCM gain `K_xi`. The objective
(documented in `dcmjax/tune.py`) trades off

* robustness: the log of the time-averaged DCM error under pushes around the recoverable boundary, and
* footstep deviation: the total footstep change under small pushes (the reason the virtual foot exists).

The tuned parameters are then validated by the push sweep of Fig. 5, paper vs tuned on one polar plot.
With `SMALL`: 4 directions, 8 pushes, a 0.8 s horizon, 3 steps; the validation sweep with 8 directions at
4 N s. Full: the defaults of `python -m experiments.tune` (8 directions, 40 pushes, 1.5 s, 50 steps) and a
36-direction sweep at 1 N s.""",
    setup_cell("03_gain_tuning", "float64, as `python -m experiments.tune` (its default)",
               "\nfrom dcmjax import tune as T\nfrom dcmjax.plot import polar_plot\nfrom experiments import fig5_polar_sweep as fig5\n"
               "from experiments.tune import plot_log"),
    """md:## The tuning loop""",
    """cfg = T.SMALL_CONFIG if SMALL else T.TuneConfig()
steps, lr = (3, 0.1) if SMALL else (50, 0.1)
theta0 = T.from_params(0.10, 0.06, 3.0)  # the paper's 10 x 6 cm virtual foot, K_xi = 3 /s
objective = T.make_objective(cfg)
print(f"batch: {len(T.push_batch(cfg)[1])} pushes, horizon {cfg.horizon} s, {steps} Adam steps, lr {lr}")
t0 = time.perf_counter()
theta, log = T.tune(objective, theta0, steps=steps, lr=lr, progress=not SMALL)
wall = time.perf_counter() - t0
doc = T.save_result(str(OUT / "tuned.json"), theta, log,
                    {"steps": steps, "lr": lr, "small": SMALL, "objective": cfg._asdict(), "wall_s": wall})
p0, p = log[0], doc["params"]
print(f"tuning: {wall:.1f} s (the first step compiles the rollout and its gradient)")
print(f"loss {log[0]['loss']:.4f} -> {min(e['loss'] for e in log):.4f}")
print(f"virtual foot {100 * p0['foot_length']:.2f} x {100 * p0['foot_width']:.2f} cm -> "
      f"{100 * p['foot_length']:.2f} x {100 * p['foot_width']:.2f} cm; K_xi {p0['k_xi']:.3f} -> {p['k_xi']:.3f} 1/s")""",
    """rows = ["| step | loss | R (robustness) | D (footstep change) [mm] | grad norm | foot [cm] | K_xi [1/s] |",
        "|---|---|---|---|---|---|---|"]
for e in log:
    gn = "-" if e["grad_norm"] is None else f"{e['grad_norm']:.3g}"
    rows.append(f"| {e['step']} | {e['loss']:.4f} | {e['robust']:.4f} | {1000 * e['deviation_m']:.2f} | {gn} | "
                f"{100 * e['foot_length']:.2f} x {100 * e['foot_width']:.2f} | {e['k_xi']:.3f} |")
display(Markdown("\\n".join(rows)))
plot_log(str(OUT / "loss.png"), log)  # loss and parameters over the steps
display(Image(filename=str(OUT / "loss.png")))""",
    """md:With the full settings, also compare the gradient with central finite differences (at the paper's parameters)
and evaluate the footstep change under small pushes before and after tuning, with the simulator's normal fall
criteria (`dcmjax.tune.footstep_deviation`).""",
    """if not SMALL:
    for k, v in T.check_gradients(objective, theta0).items():
        print(f"{k:>8}: autodiff {v['autodiff']:+.5f}, finite differences {v['fd']:+.5f} (rel. err {v['rel_err']:.1e})")
    from dcmjax.sim.lip import lip_default_params

    base = lip_default_params()
    for name, th in (("paper", theta0), ("tuned", theta)):
        ev = T.footstep_deviation(T.to_params(th, base))
        print(f"{name}: small pushes: mean total footstep change {1000 * ev['mean_total_change_m']:.2f} mm, "
              f"recovered {100 * ev['recovered_fraction']:.0f} %")
else:
    print("SMALL: gradient check and small-push evaluation skipped")""",
    """md:## Validation by the push sweep: paper vs tuned parameters

The same Fig. 5 sweep (ankle + stepping, LIP) twice: with the paper's parameters and with `--params tuned.json`.""",
    """sweep_args = (["--directions", "8", "--coarse-step", "8", "--resolution", "4", "--no-progress"] if SMALL
              else ["--directions", "36"])
common = ["--backend", "lip", "--strategies", "ankle+step", *sweep_args]
t0 = time.perf_counter()
paper = fig5.main([*common, "--out", str(OUT / "sweep_paper")])
tuned = fig5.main([*common, "--params", str(OUT / "tuned.json"), "--out", str(OUT / "sweep_tuned")])
print(f"two sweeps: {time.perf_counter() - t0:.1f} s")

dirs = np.asarray(paper["directions_deg"])
curves = {"paper (10 x 6 cm, K_xi = 3)": np.asarray(paper["max_push_ns"]["ankle+step"]),
          f"tuned ({100 * p['foot_length']:.1f} x {100 * p['foot_width']:.1f} cm, K_xi = {p['k_xi']:.2f})":
          np.asarray(tuned["max_push_ns"]["ankle+step"])}
polar_plot(str(OUT / "polar_paper_vs_tuned.png"), dirs, curves, np.asarray(paper["bound_ns"]),
           title="Max recoverable push [N s], ankle + stepping, LIP")
display(Image(filename=str(OUT / "polar_paper_vs_tuned.png")))
(lab_p, v_p), (lab_t, v_t) = curves.items()
rows = ["| direction [deg] | paper | tuned | LIP bound |", "|---|---|---|---|"]
rows += [f"| {deg:g} | {a:.0f} | {b:.0f} | {c:.1f} |" for deg, a, b, c in zip(dirs, v_p, v_t, paper["bound_ns"])]
rows.append(f"| **mean** | **{v_p.mean():.1f}** | **{v_t.mean():.1f}** | |")
display(Markdown("\\n".join(rows)))""",
    """md:With `SMALL` the tuning runs 3 steps on a short horizon, so the parameters barely move and the two curves
are close; the sweep's resolution (4 N s) is also coarser than the differences. Set `SMALL = False` for the
50-step tuning and the 1 N s sweep.""",
    """md:## The walking humanoid (MJX): virtual foot, K_xi and three whole-body gains

On the LIP nothing penalises a large virtual foot or a high gain; on a full body with a real sole, torque limits
and tracking error the trade-off appears. `dcmjax.tune_walk` tunes the virtual foot, K_xi, the velocity mix of
the DCM estimate, the trunk orientation stiffness and the swing timing through **walking** MJX rollouts (the
Fig. 5 setting) with forward-mode gradients (`jax.jacfwd`), as `python -m experiments.tune --backend mjx-walk`
does. With `SMALL`: one push on a 0.3 s horizon, 2 steps in float64 (a few minutes on a CPU, mostly compiling
the rollout's jvp); below it, toro's chosen committed run (`docs/tune_mjx_walk/toro/result.json`, a link to
the run closest to the aims, tuned in float32 on three walks; `docs/tune_mjx_walk/INDEX.md` lists every
run), validated by the 24-direction MJX sweep.""",
    """import json

from experiments import tune as tune_cli

walk_args = ["--backend", "mjx-walk", "--robot", "toro", "--no-progress", "--out", str(OUT / "tune_mjx_walk")]
walk_args += ["--small", "--validate-directions", "0"] if SMALL else ["--steps", "20", "--float32"]
t0 = time.perf_counter()
walk = tune_cli.main(walk_args)
print(f"walking tuner: {time.perf_counter() - t0:.1f} s")
rows = ["| step | loss | R | D [mm] | falls | foot [cm] | K_xi | vel_mix | k_rot | sw_frac |", "|" + "---|" * 10]
for e in walk["log"]:
    rows.append(f"| {e['step']} | {e['loss']:.4f} | {e['robust']:.4f} | {1000 * e['deviation_m']:.2f} | {e['fallen']} | "
                f"{100 * e['foot_length']:.2f} x {100 * e['foot_width']:.2f} | {e['k_xi']:.2f} | {e['vel_mix']:.3f} | "
                f"{e['k_rot']:.0f} | {e['sw_frac']:.3f} |")
display(Markdown("\\n".join(rows)))
chk = walk["config"].get("gradient_check")
if chk:
    print(f"gradient check (float64, random direction): jvp {chk['jvp']:.6g}, central differences {chk['fd']:.6g}, "
          f"relative error {chk['rel_err']:.1e}")""",
    """committed = ROOT / "docs" / "tune_mjx_walk" / "toro" / "result.json"
if committed.is_file():
    run = json.load(open(committed))
    v = run["validation"]
    print(f"committed run ({run['config']['dtype']}, {run['config']['steps']} steps): recoverable area "
          f"{v['area_before']:.0f} -> {v['area_after']:.0f} N^2 s^2 (x{v['area_after'] / v['area_before']:.3f})")
    dirs = np.asarray(v["directions_deg"])
    polar_plot(str(OUT / "polar_mjx_walk_before_after.png"), dirs,
               {"ankle+step, robot defaults": np.asarray(v["before"]["ankle+step"]),
                "ankle+step, tuned": np.asarray(v["after"]["ankle+step"])},
               title="Max recoverable push [N s], walking MJX humanoid (toro)")
    display(Image(filename=str(OUT / "polar_mjx_walk_before_after.png")))
    rows = ["| direction [deg] | defaults | tuned |", "|---|---|---|"]
    rows += [f"| {d:g} | {a:.0f} | {b:.0f} |" for d, a, b in zip(dirs, v["before"]["ankle+step"], v["after"]["ankle+step"])]
    display(Markdown("\\n".join(rows)))
else:
    print(f"no committed run at {committed}")""",
]


def _this_interpreter_kernel():
    """A KernelManager for IPython on sys.executable, whatever kernelspecs are installed (as the test)."""
    from ipykernel.kernelspec import RESOURCES, get_kernel_dict
    from jupyter_client.kernelspec import KernelSpec, KernelSpecManager
    from jupyter_client.manager import KernelManager

    class ThisInterpreter(KernelSpecManager):
        def get_kernel_spec(self, kernel_name):
            return KernelSpec(resource_dir=RESOURCES, **get_kernel_dict())

    return KernelManager(kernel_name="python3", kernel_spec_manager=ThisInterpreter())


def execute(nb, out_dir):
    """Run ``nb`` in place at the CI settings (SMALL on, outputs under ``out_dir``); raises on a cell error."""
    from nbclient import NotebookClient

    env = {"DCMJAX_NOTEBOOK_SMALL": "1", "DCMJAX_NOTEBOOK_OUT": str(out_dir),
           "MPLBACKEND": "module://matplotlib_inline.backend_inline"}
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # the kernel inherits this process's environment
    try:
        NotebookClient(nb, km=_this_interpreter_kernel(), timeout=CELL_TIMEOUT_S, kernel_name="python3",
                       record_timing=False, resources={"metadata": {"path": str(HERE)}}).execute()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.output_type == "error"]
    if errors:
        raise RuntimeError(f"cell errors: {errors}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("out_dir", nargs="?", default=str(HERE), help="where to write the .ipynb (default: notebooks/)")
    ap.add_argument("--execute", action="store_true",
                    help="run each notebook at the CI settings (SMALL) and save it with its outputs")
    ap.add_argument("--only", nargs="+", metavar="NAME", help="only these notebooks (e.g. 02_push_sweep)")
    a = ap.parse_args(argv)
    out_dir = Path(a.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for name, cells in (("01_dcm_generator", NB1), ("02_push_sweep", NB2), ("03_gain_tuning", NB3)):
        if a.only and name not in a.only:
            continue
        nb = notebook(cells)
        nbformat.validate(nb)
        path = out_dir / f"{name}.ipynb"
        if a.execute:
            t0 = time.perf_counter()
            with tempfile.TemporaryDirectory(prefix="dcmjax_nb_") as tmp:
                execute(nb, tmp)
            nbformat.validate(nb)
            nbformat.write(nb, str(path))
            print(f"executed and wrote {path} ({path.stat().st_size / 1e3:.0f} kB, {time.perf_counter() - t0:.0f} s)")
        else:
            nbformat.write(nb, str(path))
            print("wrote", path)


if __name__ == "__main__":
    sys.exit(main())
