"""Deprecated: flexarm_pin.rigid moved to flexarm_pin.control.rigid; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.rigid moved to flexarm_pin.control.rigid; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.control.rigid import (  # noqa: E402
    RigidArm,
    RigidFeedforward,
    rigid_torques,
)

__all__ = [
    "RigidArm",
    "RigidFeedforward",
    "rigid_torques",
]
