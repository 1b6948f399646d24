"""Deprecated: flexarm_pin.scenario moved to flexarm_pin.config.scenario; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.scenario moved to flexarm_pin.config.scenario; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.config.scenario import (  # noqa: E402
    check_control_path,
    desired_path,
    run_scenario,
    scenario_arm,
    scenario_controller,
)

__all__ = [
    "check_control_path",
    "desired_path",
    "run_scenario",
    "scenario_arm",
    "scenario_controller",
]
