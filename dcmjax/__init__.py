"""dcmjax: DCM walking with online push and stumble recovery, as pure JAX functions.

Mesesan, Engelsberger and Ott, "Online DCM Trajectory Adaptation for Push and Stumble
Recovery during Humanoid Locomotion", ICRA 2021.
"""

from . import hull, polygon
from .control import track_dcm, tracking_vrp
from .dcm import (
    DcmPlan,
    DcmState,
    dcm_at,
    ds_coefficients,
    gamma_ss,
    phase_at,
    plan_dcm,
    straight_walk,
    walk_duration,
)
from .gait import FootShape, Gait
from .generator import (
    GeneratorInputs,
    GeneratorOutput,
    GeneratorParams,
    GeneratorState,
    generator_tick,
    init_state,
    make_tick,
)
from .push import (
    StepAdjustment,
    StepLimits,
    ankle_set,
    limit_footstep,
    make_step_adjustment,
    step_adjustment,
)
from .stumble import stumble_offset, stumble_vrp
from .timing import TimingLimits, ankle_set_timed, dcm_at_timed, phase_at_timed, plan_dcm_timed
from .timing_rule import TimedStepAdjustment, timed_step_adjustment

__version__ = "0.1.0"

__all__ = [
    "DcmPlan",
    "DcmState",
    "FootShape",
    "Gait",
    "GeneratorInputs",
    "GeneratorOutput",
    "GeneratorParams",
    "GeneratorState",
    "StepAdjustment",
    "StepLimits",
    "TimedStepAdjustment",
    "TimingLimits",
    "ankle_set",
    "ankle_set_timed",
    "dcm_at",
    "dcm_at_timed",
    "ds_coefficients",
    "gamma_ss",
    "generator_tick",
    "init_state",
    "limit_footstep",
    "make_step_adjustment",
    "make_tick",
    "phase_at",
    "phase_at_timed",
    "plan_dcm",
    "plan_dcm_timed",
    "polygon",
    "step_adjustment",
    "straight_walk",
    "stumble_offset",
    "stumble_vrp",
    "track_dcm",
    "timed_step_adjustment",
    "tracking_vrp",
    "walk_duration",
]
