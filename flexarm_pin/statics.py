"""Deprecated: flexarm_pin.statics moved to flexarm_pin.model.statics; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.statics moved to flexarm_pin.model.statics; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.static_loads import (  # noqa: E402
    configuration_record,
    potential_energy,
    tip_load_torque,
    torque_imbalance,
)
from flexarm_pin.model.statics import (  # noqa: E402
    Equilibrium,
    closed_loop_equilibrium,
    static_equilibrium,
)

__all__ = [
    "Equilibrium",
    "closed_loop_equilibrium",
    "configuration_record",
    "potential_energy",
    "static_equilibrium",
    "tip_load_torque",
    "torque_imbalance",
]
