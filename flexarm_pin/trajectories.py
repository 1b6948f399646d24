"""Deprecated: flexarm_pin.trajectories moved to flexarm_pin.control.trajectories; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.trajectories moved to flexarm_pin.control.trajectories; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.control.trajectories import (  # noqa: E402
    DEFAULT_EXTENSION,
    DEFAULT_T_F,
    KINDS,
    PATHS,
    TipPath,
    ends_desired,
    joint_desired,
    linear_path,
    make_path,
    parabolic_path,
    peisekah,
    tip_desired,
    two_link_lengths,
)

__all__ = [
    "DEFAULT_EXTENSION",
    "DEFAULT_T_F",
    "KINDS",
    "PATHS",
    "TipPath",
    "ends_desired",
    "joint_desired",
    "linear_path",
    "make_path",
    "parabolic_path",
    "peisekah",
    "tip_desired",
    "two_link_lengths",
]
