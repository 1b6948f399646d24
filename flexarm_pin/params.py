"""Deprecated: flexarm_pin.params moved to flexarm_pin.model.params; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.params moved to flexarm_pin.model.params; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.params import (  # noqa: E402
    DISCRETIZATIONS,
    ArmParams,
    EndBodyParams,
    LinkParams,
    PayloadParams,
    check_pair,
    check_real,
    paper_arm,
)

__all__ = [
    "DISCRETIZATIONS",
    "ArmParams",
    "EndBodyParams",
    "LinkParams",
    "PayloadParams",
    "check_pair",
    "check_real",
    "paper_arm",
]
