"""Deprecated: flexarm_pin.reduce moved to flexarm_pin.design.reduce; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.reduce moved to flexarm_pin.design.reduce; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.design.reduce import (  # noqa: E402
    BALANCED_EXTRA,
    RIGID_SEPARATION,
    balanced_truncation,
    frequency_response_error,
    joint_count,
    modal_truncation,
)

__all__ = [
    "BALANCED_EXTRA",
    "RIGID_SEPARATION",
    "balanced_truncation",
    "frequency_response_error",
    "joint_count",
    "modal_truncation",
]
