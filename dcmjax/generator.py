"""One tick of the reference trajectory generator (Fig. 1 of the paper).

planned footsteps --(plan)--> push recovery (stepping strategy, kinematic limits)
--> stumble recovery (eq. (28)) --> reference DCM/VRP --> tracking law (10).

``generator_tick(params, state, inputs) -> (state, output)`` is pure: a controller
calls it at 1 kHz, ``jax.vmap`` batches it over robots, ``lax.scan`` runs it in time.

State and its update
--------------------
``state.footsteps`` holds the *adjusted* footsteps p_push. Each tick:

1. the phase is found from the time; at the tick where a single support ends, the
   swing foot's last tracking error (its touchdown error, eq. (27)) is added to the
   footstep it landed on, which is then where the foot really is;
2. during single support of step i the stumble offset (t/T_SS) r~ of eq. (28) is added
   to p_{i+1} for the reference (not stored);
3. the reference DCM of that plan gives the error xi~ = xi - xi_ref (eq. (11));
   its part outside the ankle set moves the adjustable footstep by dp (eq. (22)),
   clipped to the kinematic limits, and stored: later ticks see the adjusted plan, so
   an error that the adjustment already absorbed is not corrected twice;
4. the reference DCM is updated by f_step dp (exact: the DCM is linear in the
   footsteps, and the moved footstep never carries the current VRP);
5. the commanded VRP follows from eq. (10).

Step-timing adaptation (off by default)
---------------------------------------
A state made by ``init_state(footsteps, timing=True)`` carries the change of every step's
single-support duration (``ss_change``); the phase, the reference and the ankle set then
follow the re-timed walk (:mod:`dcmjax.timing`), and with ``params.timing > 0`` step 3
first re-times the remaining single support when the adjusted footstep would leave the
limits (the rule of :mod:`dcmjax.timing`), then adjusts the footstep at the new timing.
A state without ``ss_change`` (the default) runs exactly the paper's generator.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from . import polygon
from ._validate import check_finite, check_nonnegative, check_shape, checked_jit
from .control import tracking_vrp
from .dcm import SINGLE, boundaries_from_footsteps, dcm_from_boundaries, phase_at, walking_step
from .gait import FootShape, Gait
from .push import StepLimits, adjustment_from_error, ankle_terms, check_replan, limit_footstep, replanned_terms
from .stumble import stumble_offset
from .timing import TimingLimits, phase_at_timed
from .timing_rule import retime_and_adjust


class GeneratorParams(NamedTuple):
    """Everything a user may sweep or differentiate (all traced leaves).

    gait: timing and CoM height.
    foot: the *virtual* foot that triggers stepping (paper: 10 x 6 cm).
    limits: kinematic limits of adjusted footsteps.
    k_xi: DCM tracking gain K_xi [1/s], (3,).
    stepping: 1.0 enables the stepping strategy, 0.0 gives the ankle strategy alone.
    stumble: 1.0 enables the VRP adaptation of eq. (28), 0.0 disables it.
    timing: 1.0 enables step-timing adaptation (needs a state from
        ``init_state(footsteps, timing=True)``), 0.0 (default) keeps the planned durations.
    timing_limits: bounds on a re-timed single support (:class:`dcmjax.TimingLimits`).
    replan: in [0, 1]; the share of each footstep adjustment that also moves every later
        footstep of the plan (0, the paper: the rest of the plan stays where it was, so the
        walk steps back onto it; 1: the walk goes on from where the robot stepped, keeping
        the planned step lengths). With step timing (a timed state) the re-timing rule and
        the step both use the gain of that joint move (:func:`dcmjax.timing_rule.retime_and_adjust`).
    """

    gait: Gait = Gait()
    foot: FootShape = FootShape(polygon.rectangle(0.05, 0.03))
    limits: StepLimits = StepLimits()
    k_xi: jnp.ndarray = jax.device_put(np.full(3, 3.0))
    stepping: float = 1.0
    stumble: float = 1.0
    timing: float = 0.0
    timing_limits: TimingLimits = TimingLimits()
    replan: float = 0.0


class GeneratorState(NamedTuple):
    """footsteps: (n+1, 3) adjusted footsteps; phase_code: int32, 2*step + (kind != SS);
    swing_error: (2,) swing-foot error seen at the previous tick [m]; ss_change: (n+1,)
    change of each step's single-support duration from ``gait.t_ss`` [s] (step-timing
    adaptation), or None: the planned durations, the paper's generator."""

    footsteps: jnp.ndarray
    phase_code: jnp.ndarray
    swing_error: jnp.ndarray
    ss_change: jnp.ndarray | None = None


class GeneratorInputs(NamedTuple):
    """t: time since the start of the walk [s]; xi: measured DCM (3,) [m];
    swing_error: (2,) r - r_ref of the swing foot [m] (zeros when unknown);
    xi_step: (3,) the DCM that the push-recovery law (eqs. (21)-(26)) judges [m], when
    it should differ from the one the tracking law (10) uses (default: ``xi``)."""

    t: jnp.ndarray
    xi: jnp.ndarray
    swing_error: jnp.ndarray
    xi_step: jnp.ndarray | None = None


class GeneratorOutput(NamedTuple):
    """xi_ref, xi_dot_ref, vrp_ref: (3,) reference of eq. (10); vrp_cmd: (3,) commanded
    VRP; footsteps: (n+1, 3) adjusted footsteps; step, kind, local_time: the phase;
    index: the adjustable footstep this tick (-1: none, or stepping off); dp: (2,) applied
    (limited) adjustment, zero when the error is inside the ankle set;
    dp_unlimited: (2,) eq. (22) before limits; xi_error, xi_error_ankle, xi_error_step:
    (2,) the split of eq. (11); ss_duration: the single-support duration of the current
    step [s] (re-timed or planned)."""

    xi_ref: jnp.ndarray
    xi_dot_ref: jnp.ndarray
    vrp_ref: jnp.ndarray
    vrp_cmd: jnp.ndarray
    footsteps: jnp.ndarray
    step: jnp.ndarray
    kind: jnp.ndarray
    local_time: jnp.ndarray
    index: jnp.ndarray
    dp: jnp.ndarray
    dp_unlimited: jnp.ndarray
    xi_error: jnp.ndarray
    xi_error_ankle: jnp.ndarray
    xi_error_step: jnp.ndarray
    ss_duration: jnp.ndarray = None


def _phase_code(ph):
    return 2 * ph.step + (ph.kind != SINGLE).astype(jnp.int32)


def init_state(footsteps, timing: bool = False) -> GeneratorState:
    """Generator state before the first tick (standing). ``timing`` (static): carry the
    single-support durations, so that ``params.timing`` can re-time them."""
    footsteps = jnp.asarray(footsteps)
    change = jnp.zeros(footsteps.shape[0], footsteps.dtype) if timing else None
    return GeneratorState(footsteps, jnp.asarray(0, jnp.int32), jnp.zeros(2, footsteps.dtype), change)


def ss_durations(gait: Gait, state: GeneratorState):
    """Single-support duration of every step (n+1,) [s] in ``state`` (planned ones if the
    state carries no timing)."""
    n1 = state.footsteps.shape[0]
    if state.ss_change is None:
        return jnp.full((n1,), jnp.asarray(gait.t_ss, state.footsteps.dtype))
    return gait.t_ss + state.ss_change


def phase_of(gait: Gait, state: GeneratorState, t):
    """The phase at time ``t`` of the walk in ``state`` (re-timed if it carries timing)."""
    if state.ss_change is None:
        return phase_at(gait, state.footsteps.shape[0] - 1, t)
    return phase_at_timed(gait, gait.t_ss + state.ss_change, t)


def tick(params: GeneratorParams, state: GeneratorState, inputs: GeneratorInputs):
    """One generator tick (unchecked; see :func:`generator_tick`)."""
    gait = params.gait
    feet = state.footsteps
    n = feet.shape[0] - 1
    timed = state.ss_change is not None  # static: the state's structure
    ph = phase_of(gait, state, inputs.t)
    code = _phase_code(ph)
    xi_step = inputs.xi if inputs.xi_step is None else inputs.xi_step

    # 1. touchdown: the foot swung in the previous single support lands where it is
    prev_step, prev_ss = state.phase_code // 2, (state.phase_code % 2) == 0
    landed = prev_ss & (code != state.phase_code) & (prev_step >= 1)
    land_idx = jnp.clip(prev_step + 1, 0, n)
    feet = feet.at[land_idx, :2].add(jnp.where(landed, params.stumble * state.swing_error, 0.0))

    # 2. stumble offset of eq. (28) on the footstep being swung to (reference only)
    in_ss = ph.kind == SINGLE
    swing_idx = jnp.clip(ph.step + 1, 0, n)
    i = walking_step(ph, n)
    t_ss_steps = ss_durations(gait, state) if timed else None
    t_ss_cur = t_ss_steps[i] if timed else gait.t_ss
    off = stumble_offset(inputs.swing_error, ph.local_time, t_ss_cur)
    feet_ref = feet.at[swing_idx, :2].add(jnp.where(in_ss, params.stumble * off, 0.0))

    # 3. push recovery on the reference plan (re-timing the single support first, if on)
    if timed:
        on = (params.timing > 0) & (params.stepping > 0)
        res, ref, terms, adj = retime_and_adjust(feet_ref, feet, gait, params.foot, params.limits,
                                                 params.timing_limits, t_ss_steps, ph, xi_step[:2], on,
                                                 params.stepping, params.replan)
        active, dp, idx = res.index >= 0, res.dp, jnp.clip(res.index, 0, n)
        # only a re-timing writes (the stored change is kept bit for bit otherwise)
        ss_change = jnp.where((jnp.arange(n + 1) == i) & res.retiming.changed, res.t_ss - gait.t_ss, state.ss_change)
        ss_duration = res.t_ss
    else:
        ref = dcm_from_boundaries(boundaries_from_footsteps(feet_ref, gait, i), gait, ph)
        # d xi / d p_index, with the share `replan` of the later footsteps moving along
        terms = replanned_terms(ankle_terms(feet_ref, gait, ph), n, params.replan)
        adj = adjustment_from_error(terms, params.foot, xi_step[:2] - ref.xi[:2])
        idx = jnp.clip(adj.index, 0, n)
        active = (adj.index >= 0) & (params.stepping > 0)
        target = limit_footstep(feet[idx, :2] + params.stepping * adj.dp, feet[jnp.clip(terms.stance, 0, n)],
                                params.limits, feet[idx, :2])
        dp = jnp.where(active, target - feet[idx, :2], 0.0)
        ss_change, ss_duration = None, jnp.asarray(gait.t_ss, feet.dtype)
    later = (jnp.arange(n + 1) > idx)[:, None]
    feet = feet.at[:, :2].add(jnp.where(later, params.replan * dp, 0.0))
    feet = feet.at[idx, :2].add(dp)

    # 4. reference after the adjustment (linear in the footstep), 5. tracking law (10)
    xi_ref = ref.xi.at[:2].add(terms.f_step * dp)
    vrp_ref = ref.vrp
    b = gait.b
    xi_dot_ref = (xi_ref - vrp_ref) / b
    vrp_cmd = tracking_vrp(inputs.xi, xi_ref, vrp_ref, params.k_xi, b)

    new_state = GeneratorState(feet, code, jnp.asarray(inputs.swing_error[:2], feet.dtype), ss_change)
    out = GeneratorOutput(
        xi_ref, xi_dot_ref, vrp_ref, vrp_cmd, feet, ph.step, ph.kind, ph.local_time,
        jnp.where(active, adj.index, -1), dp, adj.dp, adj.xi_error, adj.xi_error_ankle, adj.xi_error_step,
        ss_duration,
    )
    return new_state, out


def validate_params(params: GeneratorParams) -> None:
    if not isinstance(params, GeneratorParams):
        raise ValueError(f"params: expected GeneratorParams, got {type(params).__name__}")
    params.gait.validate()
    params.foot.validate()
    params.limits.validate()
    if np.shape(params.k_xi) not in ((), (3,)):
        raise ValueError(f"params.k_xi: expected a scalar or shape (3,), got {np.shape(params.k_xi)}")
    check_nonnegative("params.k_xi", params.k_xi)
    check_nonnegative("params.stepping", params.stepping)
    check_nonnegative("params.stumble", params.stumble)
    check_nonnegative("params.timing", params.timing)
    check_replan("params.replan", params.replan)
    if not isinstance(params.timing_limits, TimingLimits):
        raise ValueError(f"params.timing_limits: expected a dcmjax.TimingLimits, got {type(params.timing_limits).__name__}")
    params.timing_limits.validate()


def _check_tick(params, state, inputs):
    validate_params(params)
    check_shape("state.footsteps", state.footsteps, (None, 3))
    check_finite("state.footsteps", state.footsteps)
    check_shape("inputs.t", inputs.t, ())
    check_finite("inputs.t", inputs.t)
    check_shape("inputs.xi", inputs.xi, (3,))
    check_finite("inputs.xi", inputs.xi)
    check_shape("inputs.swing_error", inputs.swing_error, (2,))
    check_finite("inputs.swing_error", inputs.swing_error)
    if inputs.xi_step is not None:
        check_shape("inputs.xi_step", inputs.xi_step, (3,))
        check_finite("inputs.xi_step", inputs.xi_step)
    if state.ss_change is not None:
        check_shape("state.ss_change", state.ss_change, (np.shape(state.footsteps)[0],))
        check_finite("state.ss_change", state.ss_change)


generator_tick = checked_jit(_check_tick)(tick)
generator_tick.__doc__ = """Jitted, checked generator tick: ``(params, state, inputs) -> (state, output)``.

See the module docstring for what one tick does. Batch with ``jax.vmap``."""


def make_tick(params: GeneratorParams, fields: tuple | None = ("vrp_cmd", "xi_ref", "xi_dot_ref", "vrp_ref")):
    """A jitted tick for a controller loop with fixed parameters: ``(state, inputs) -> (state, *fields)``.

    ``params`` is checked once here and baked into the compiled function (change it by
    calling ``make_tick`` again); ``fields`` picks the outputs returned (``None``: the whole
    :class:`GeneratorOutput`). Fewer arrays in and out make a 1 kHz call cheaper: on the CPU
    each array crossing the jit boundary costs about a microsecond. For the lowest latency
    also set ``jax.config.update("jax_cpu_enable_async_dispatch", False)``.
    """
    validate_params(params)
    if fields is not None:
        bad = [f for f in fields if f not in GeneratorOutput._fields]
        if bad:
            raise ValueError(f"fields: unknown output(s) {bad}; choose from {GeneratorOutput._fields}")
    params = jax.tree_util.tree_map(jnp.asarray, params)

    def run(state, inputs):
        new_state, out = tick(params, state, inputs)
        if fields is None:
            return new_state, out
        return (new_state, *(getattr(out, f) for f in fields))

    return jax.jit(run)
