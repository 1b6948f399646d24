"""Deprecated: flexarm_pin.integrate moved to flexarm_pin.simulation.integrate; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.integrate moved to flexarm_pin.simulation.integrate; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.errors import SimulationDiverged, SimulationStalled  # noqa: E402
from flexarm_pin.simulation.feedback import (  # noqa: E402
    Controller,
)
from flexarm_pin.simulation.integrate import (  # noqa: E402
    ERROR_CONSTANTS,
    FRICTION_WEIGHT,
    INITIAL_DT,
    JUMP_WINDOW,
    MAX_GROWTH,
    MAX_RATE,
    MIN_SHRINK,
    REJECTED_EXPONENT,
    RUNAWAY_ACCELERATION,
    RUNAWAY_RATE,
    SAFETY,
    SLOW_CALL_S,
    STALL_ADVANCE,
    STALL_FIX,
    STALL_FRACTION,
    STALL_MEAN_STEP,
    STALL_STEPS,
    STALL_WALL_S,
    ImexBdf,
    Progress,
    default_order,
    feedback_gains,
    resolved_stepping,
    sample_bytes,
    sample_times,
    simulate,
    stall_cause,
    zero_input,
)

__all__ = [
    "ERROR_CONSTANTS",
    "FRICTION_WEIGHT",
    "INITIAL_DT",
    "JUMP_WINDOW",
    "MAX_GROWTH",
    "MAX_RATE",
    "MIN_SHRINK",
    "REJECTED_EXPONENT",
    "RUNAWAY_ACCELERATION",
    "RUNAWAY_RATE",
    "SAFETY",
    "SLOW_CALL_S",
    "STALL_ADVANCE",
    "STALL_FIX",
    "STALL_FRACTION",
    "STALL_MEAN_STEP",
    "STALL_STEPS",
    "STALL_WALL_S",
    "Controller",
    "ImexBdf",
    "Progress",
    "SimulationDiverged",
    "SimulationStalled",
    "default_order",
    "feedback_gains",
    "resolved_stepping",
    "sample_bytes",
    "sample_times",
    "simulate",
    "stall_cause",
    "zero_input",
]
