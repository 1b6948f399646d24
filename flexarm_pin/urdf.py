"""Deprecated: flexarm_pin.urdf moved to flexarm_pin.model.urdf; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.urdf moved to flexarm_pin.model.urdf; the old path goes in the next release", DeprecationWarning, stacklevel=2
)

from flexarm_pin.model.urdf import (  # noqa: E402
    EFFORT_LIMIT,
    FLEXARM_NAMESPACE,
    HUB_HEIGHT,
    HUB_RADIUS,
    JOINT_LIMIT,
    PAYLOAD_RADIUS,
    VELOCITY_LIMIT,
    Masses,
    UrdfText,
    arm_to_urdf,
    template_dir,
)

__all__ = [
    "EFFORT_LIMIT",
    "FLEXARM_NAMESPACE",
    "HUB_HEIGHT",
    "HUB_RADIUS",
    "JOINT_LIMIT",
    "PAYLOAD_RADIUS",
    "VELOCITY_LIMIT",
    "Masses",
    "UrdfText",
    "arm_to_urdf",
    "template_dir",
]
