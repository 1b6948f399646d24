"""Deprecated: flexarm_pin.dynamics moved to flexarm_pin.model.dynamics; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.dynamics moved to flexarm_pin.model.dynamics; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.dynamics import (  # noqa: E402
    LOCK_FACTOR,
    elastic_energy,
    forward_dynamics,
    friction_state_rate,
    gravity_energy,
    joint_torque,
    kinetic_energy,
    lock_armature,
    motor_disturbance,
    prescribed_forward_dynamics,
    state_jacobian,
)

__all__ = [
    "LOCK_FACTOR",
    "elastic_energy",
    "forward_dynamics",
    "friction_state_rate",
    "gravity_energy",
    "joint_torque",
    "kinetic_energy",
    "lock_armature",
    "motor_disturbance",
    "prescribed_forward_dynamics",
    "state_jacobian",
]
