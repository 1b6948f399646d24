"""Deprecated: flexarm_pin.prescribed moved to flexarm_pin.simulation.prescribed; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.prescribed moved to flexarm_pin.simulation.prescribed; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.prescribed import (  # noqa: E402
    AngleTable,
    Motion,
    PrescribedMotion,
    hold_driven,
    lock_driven,
    release_driven,
    torque_columns,
)

__all__ = [
    "AngleTable",
    "Motion",
    "PrescribedMotion",
    "hold_driven",
    "lock_driven",
    "release_driven",
    "torque_columns",
]
