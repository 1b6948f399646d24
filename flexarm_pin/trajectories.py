"""Deprecated: flexarm_pin.trajectories moved to flexarm_pin.control.trajectories; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.trajectories moved to flexarm_pin.control.trajectories; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.control.trajectories import (  # noqa: E402
    KINDS,
    TipPath,
    ends_desired,
    joint_desired,
    linear_path,
    parabolic_path,
    peisekah,
    tip_desired,
)

__all__ = [
    "KINDS",
    "TipPath",
    "ends_desired",
    "joint_desired",
    "linear_path",
    "parabolic_path",
    "peisekah",
    "tip_desired",
]
