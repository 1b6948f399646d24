"""Deprecated: flexarm_pin.lqg_study moved to flexarm_pin.studies.lqg_study; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.lqg_study moved to flexarm_pin.studies.lqg_study; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.lqg_study import (  # noqa: E402
    ANGLE_WEIGHT,
    FLEXIBLE_MODES,
    INPUT_WEIGHT,
    MEASUREMENT_NOISE,
    SAMPLE_TIME,
    SETTLED,
    TIP_WEIGHT,
    TORQUE_NOISE,
    Row,
    compare_on_line,
    figures,
    paper_lqg,
)

__all__ = [
    "ANGLE_WEIGHT",
    "FLEXIBLE_MODES",
    "INPUT_WEIGHT",
    "MEASUREMENT_NOISE",
    "SAMPLE_TIME",
    "SETTLED",
    "TIP_WEIGHT",
    "TORQUE_NOISE",
    "Row",
    "compare_on_line",
    "figures",
    "paper_lqg",
]
