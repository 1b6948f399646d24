"""Deprecated: flexarm_pin.stepping moved to flexarm_pin.simulation.stepping; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.stepping moved to flexarm_pin.simulation.stepping; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.stepping import (  # noqa: E402
    DEFAULT_DT,
    DEFAULT_TOL,
    GRID_ROUNDING,
    MAX_SAMPLE_BYTES,
    MAX_SAMPLES,
    MIN_STEP,
    ORDERS,
    Adaptive,
    Fixed,
    Stepping,
    check_order,
    check_step,
    check_stepping,
    check_times,
)

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_TOL",
    "GRID_ROUNDING",
    "MAX_SAMPLES",
    "MAX_SAMPLE_BYTES",
    "MIN_STEP",
    "ORDERS",
    "Adaptive",
    "Fixed",
    "Stepping",
    "check_order",
    "check_step",
    "check_stepping",
    "check_times",
]
