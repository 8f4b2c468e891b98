"""What a walking MJX rollout (:mod:`.mjx_walk_tsc`) returns, and how the figure scripts
read it: per-tick traces, the outcome, where the feet landed, the LIP-compatible view."""

from __future__ import annotations

from typing import NamedTuple

import jax.numpy as jnp
import numpy as np

from ..gait import Gait


class TscTrace(NamedTuple):
    t: jnp.ndarray
    com: jnp.ndarray
    xi: jnp.ndarray
    xi_ref: jnp.ndarray
    vrp_cmd: jnp.ndarray
    cop: jnp.ndarray
    feet: jnp.ndarray  # (2, 3)
    swing_ref: jnp.ndarray  # (3,)
    step: jnp.ndarray
    kind: jnp.ndarray
    w: jnp.ndarray  # (2,) load fractions
    pelvis: jnp.ndarray
    pelvis_tilt: jnp.ndarray
    tau: jnp.ndarray
    force: jnp.ndarray
    fallen: jnp.ndarray
    xi_com: jnp.ndarray  # DCM from the whole-body CoM velocity (for comparison)
    # the generator's view, same names as dcmjax.sim.lip.Trace (the figure scripts read both)
    vrp_ref: jnp.ndarray  # (3,)
    footsteps: jnp.ndarray  # (n+1, 3) adjusted footsteps
    index: jnp.ndarray
    xi_error: jnp.ndarray  # (2,) eq. (11) split
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray
    swing: jnp.ndarray  # (3,) swing-foot site in single support (the stance foot's otherwise)
    swing_error: jnp.ndarray  # (2,) r - r_ref fed to the generator
    qpos: jnp.ndarray  # (nq,) the state this tick's control saw (for rendering)
    ss_duration: jnp.ndarray = None  # the current step's single support [s] (re-timed or planned)


class TscResult(NamedTuple):
    fallen: jnp.ndarray
    t_fall: jnp.ndarray
    xi_err_rms: jnp.ndarray
    xi_err_max: jnp.ndarray
    slip: jnp.ndarray  # total horizontal path of support feet [m]
    slip_max: jnp.ndarray  # max displacement of a foot within one support phase [m]
    final_step: jnp.ndarray  # phase step at the fall (or the end)
    footsteps: jnp.ndarray
    final_xi_error: jnp.ndarray  # |xi - xi_ref| at the last tick [m] (inf after a fall)
    ok_ticks: jnp.ndarray  # ticks before any fall (the count behind xi_err_rms)
    ss_change: jnp.ndarray = None  # (n+1,) change of each step's single support [s] (zeros: planned timing)


def landed_footsteps(trace: TscTrace, gait: Gait, n: int):
    """Where each footstep really landed: ``(xy (n+1, 2) [m], tick (n+1,))``, the foot's site
    at the middle of the double support after its touchdown and that tick's index
    (footsteps 0, 1: the start, tick 0; NaN / -1 when the walk fell or the run ended
    before). ``trace``: one robot's NumPy trace."""
    t = np.asarray(trace.t)
    feet = np.asarray(trace.feet)
    xy = np.full((n + 1, 2), np.nan)
    tick = np.full(n + 1, -1)
    xy[:2], tick[:2] = feet[0, :2, :2], 0
    for k in range(2, n + 1):
        t_mid = gait.single_support_start(k - 1) + float(gait.t_ss) + 0.5 * float(gait.t_ds)
        j = int(np.searchsorted(t, t_mid))
        if j >= len(t) or np.asarray(trace.fallen)[j]:
            break
        xy[k], tick[k] = feet[j, k % 2, :2], j
    return xy, tick


def as_lip_result(res: TscResult, footsteps, trace=None, xi_tol: float = 0.05):
    """The outcome as a :class:`dcmjax.sim.lip.RolloutResult` (recovered = not fallen and
    the final DCM error below ``xi_tol`` [m], as on the LIP), so that the figure scripts
    read both simulators alike."""
    from .lip import RolloutResult

    change = jnp.linalg.norm(res.footsteps[..., :2] - jnp.asarray(footsteps)[..., :2], axis=-1)
    recovered = ~res.fallen & (res.final_xi_error < xi_tol)
    return RolloutResult(recovered, res.t_fall, res.xi_err_max, change, res.final_xi_error, trace)
