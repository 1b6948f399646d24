"""Deprecated: flexarm_pin.torques moved to flexarm_pin.model.torques; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.torques moved to flexarm_pin.model.torques; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.torques import (  # noqa: E402
    PAPER_COGGING_COEFFICIENTS,
    CoggingParams,
    Disturbances,
    FrictionParams,
    cogging_slope,
    cogging_torque,
    damper_torque,
    friction_limit,
    friction_rate,
    friction_rate_jacobian,
    spring_energy,
    spring_torque,
)

__all__ = [
    "PAPER_COGGING_COEFFICIENTS",
    "CoggingParams",
    "Disturbances",
    "FrictionParams",
    "cogging_slope",
    "cogging_torque",
    "damper_torque",
    "friction_limit",
    "friction_rate",
    "friction_rate_jacobian",
    "spring_energy",
    "spring_torque",
]
