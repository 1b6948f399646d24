"""Deprecated: flexarm_pin.rest_to_rest moved to flexarm_pin.studies.rest_to_rest; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.rest_to_rest moved to flexarm_pin.studies.rest_to_rest; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.rest_to_rest import (  # noqa: E402
    AMPLITUDE,
    KD,
    KP,
    MOVE_TIME,
    SETTLE_PERIODS,
    TOL,
    MoveResult,
    design_mode,
    rest_to_rest_study,
    simulate_move,
)

__all__ = [
    "AMPLITUDE",
    "KD",
    "KP",
    "MOVE_TIME",
    "SETTLE_PERIODS",
    "TOL",
    "MoveResult",
    "design_mode",
    "rest_to_rest_study",
    "simulate_move",
]
