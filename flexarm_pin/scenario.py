"""Deprecated: flexarm_pin.scenario moved to flexarm_pin.config.scenario; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.scenario moved to flexarm_pin.config.scenario; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.config.scenario import (  # noqa: E402
    desired_path,
    run_scenario,
    scenario_arm,
    scenario_controller,
)

__all__ = [
    "desired_path",
    "run_scenario",
    "scenario_arm",
    "scenario_controller",
]
