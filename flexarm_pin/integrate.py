"""Deprecated: flexarm_pin.integrate moved to flexarm_pin.simulation.integrate; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.integrate moved to flexarm_pin.simulation.integrate; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

# the stepper and the stall watch moved on from simulation.integrate to simulation.stepper and simulation.watch
from flexarm_pin.errors import (  # noqa: E402
    SimulationDiverged,
    SimulationInterrupted,
    SimulationStalled,
)
from flexarm_pin.simulation.feedback import (  # noqa: E402
    Controller,
)
from flexarm_pin.simulation.integrate import (  # noqa: E402
    MAX_RATE,
    SAMPLE_REACHED,
    RunProgress,
    check_initial_state,
    default_order,
    resolved_stepping,
    sample_bytes,
    sample_times,
    simulate,
    with_drive,
    zero_input,
)
from flexarm_pin.simulation.stepper import (  # noqa: E402
    ERROR_CONSTANTS,
    FRICTION_WEIGHT,
    INITIAL_DT,
    MAX_GROWTH,
    MIN_SHRINK,
    REJECTED_EXPONENT,
    SAFETY,
    ImexBdf,
    StepControl,
    feedback_gains,
)
from flexarm_pin.simulation.watch import (  # noqa: E402
    JUMP_WINDOW,
    RUNAWAY_ACCELERATION,
    RUNAWAY_RATE,
    SLOW_CALL_S,
    STALL_ADVANCE,
    STALL_FIX,
    STALL_FRACTION,
    STALL_MEAN_STEP,
    STALL_STEPS,
    STALL_WALL_S,
    StallWatch,
    stall_cause,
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
    "SAMPLE_REACHED",
    "SLOW_CALL_S",
    "STALL_ADVANCE",
    "STALL_FIX",
    "STALL_FRACTION",
    "STALL_MEAN_STEP",
    "STALL_STEPS",
    "STALL_WALL_S",
    "Controller",
    "ImexBdf",
    "RunProgress",
    "SimulationDiverged",
    "SimulationInterrupted",
    "SimulationStalled",
    "StallWatch",
    "StepControl",
    "check_initial_state",
    "default_order",
    "feedback_gains",
    "resolved_stepping",
    "sample_bytes",
    "sample_times",
    "simulate",
    "stall_cause",
    "with_drive",
    "zero_input",
]
