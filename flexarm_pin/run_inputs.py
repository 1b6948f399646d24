"""Deprecated: flexarm_pin.run_inputs moved to flexarm_pin.config.run_inputs; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.run_inputs moved to flexarm_pin.config.run_inputs; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.config.run_inputs import (  # noqa: E402
    PRESCRIBED_MATCH,
    initial_record,
    initial_state,
    scenario_initial_state,
    scenario_prescribed,
    scenario_torque_table,
)

__all__ = [
    "PRESCRIBED_MATCH",
    "initial_record",
    "initial_state",
    "scenario_initial_state",
    "scenario_prescribed",
    "scenario_torque_table",
]
