"""Deprecated: flexarm_pin.urdf moved to flexarm_pin.model.urdf; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.urdf moved to flexarm_pin.model.urdf; the old path goes in the next release", DeprecationWarning, stacklevel=2
)

from flexarm_pin.core.templates import (  # noqa: E402
    template_dir,
)
from flexarm_pin.model.chain import HUB_HEIGHT, HUB_RADIUS, PAYLOAD_RADIUS, Masses  # noqa: E402  (moved there from urdf)
from flexarm_pin.model.urdf import (  # noqa: E402
    EFFORT_LIMIT,
    FLEXARM_NAMESPACE,
    JOINT_LIMIT,
    VELOCITY_LIMIT,
    UrdfText,
    arm_to_urdf,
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
