"""Configuration files: TOML arm files and scenarios, and the run's inputs built from them.

The names of the former module ``flexarm_pin.config`` (now ``flexarm_pin.config.files``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import importlib
import warnings

_MOVED = (  # the former module's public names
    "AFTER_END",
    "ARM_FILE_LINE",
    "ARM_KEYS",
    "ArmFile",
    "ArmSource",
    "COGGING_KEYS",
    "CONTROL_KEYS",
    "DAMPING_KEYS",
    "END_BODY_KEYS",
    "END_BODY_REQUIRED",
    "FEEDFORWARDS",
    "FRICTION_KEYS",
    "GIVEN_AS",
    "INPUT_KEYS",
    "InitialSettings",
    "LINK_KEYS",
    "PAYLOAD_KEYS",
    "RIGID_EXCLUDED",
    "RIG_LINK_KEYS",
    "RIG_PAYLOAD_KEYS",
    "SCENARIO_SECTIONS",
    "SENSOR_MODEL_KIND",
    "SIMULATION_KEYS",
    "STEPPING_KEYS",
    "Scenario",
    "SimulationSettings",
    "TABLE_HEADER",
    "TrajectorySettings",
    "arm_from_dict",
    "arm_to_dict",
    "arm_to_toml",
    "control_from_dict",
    "defaulted_keys",
    "disturbances_from_dict",
    "end_body_from_table",
    "initial_from_dict",
    "instrument_tables",
    "is_arm_file",
    "link_from_table",
    "load_arm",
    "load_scenario",
    "read_arm_file",
    "read_scenario",
    "read_toml",
    "scenario_from_dict",
    "stepping_from_options",
    "with_arm_file",
    "with_segments",
)


def __getattr__(name: str):
    if name in _MOVED:
        warnings.warn(
            "flexarm_pin.config moved to flexarm_pin.config.files; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("flexarm_pin.config.files"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
