"""Configuration files: TOML arm files and scenarios, and the run's inputs built from them.

The names of the former module ``flexarm_pin.config`` (now ``flexarm_pin.config.files`` and its neighbours) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import flexarm_pin.core.former as former_paths

_MESSAGE = "flexarm_pin.config moved to flexarm_pin.config.files; the old path goes in the next release"
_MOVED = {  # the former module's public names -> where each lives now
    "AFTER_END": "flexarm_pin.control.controllers",
    "ARM_FILE_LINE": "flexarm_pin.config.files",
    "ARM_KEYS": "flexarm_pin.config.arm_file",
    "ArmFile": "flexarm_pin.config.arm_file",
    "ArmSource": "flexarm_pin.config.files",
    "COGGING_KEYS": "flexarm_pin.config.files",
    "CONTROL_KEYS": "flexarm_pin.config.files",
    "DAMPING_KEYS": "flexarm_pin.config.arm_file",
    "DRIVE_KEYS": "flexarm_pin.config.arm_file",
    "END_BODY_KEYS": "flexarm_pin.config.arm_file",
    "END_BODY_REQUIRED": "flexarm_pin.config.arm_file",
    "FEEDFORWARDS": "flexarm_pin.config.files",
    "FRICTION_KEYS": "flexarm_pin.config.files",
    "GIVEN_AS": "flexarm_pin.config.arm_file",
    "INPUT_KEYS": "flexarm_pin.config.files",
    "InitialSettings": "flexarm_pin.config.files",
    "LINK_KEYS": "flexarm_pin.config.arm_file",
    "PAYLOAD_KEYS": "flexarm_pin.config.arm_file",
    "RIGID_EXCLUDED": "flexarm_pin.config.arm_file",
    "RIG_LINK_KEYS": "flexarm_pin.config.arm_file",
    "RIG_PAYLOAD_KEYS": "flexarm_pin.config.arm_file",
    "SCENARIO_SECTIONS": "flexarm_pin.config.files",
    "SENSOR_MODEL_KIND": "flexarm_pin.config.arm_file",
    "SIMULATION_KEYS": "flexarm_pin.config.files",
    "STEPPING_KEYS": "flexarm_pin.config.files",
    "Scenario": "flexarm_pin.config.files",
    "SimulationSettings": "flexarm_pin.config.files",
    "TABLE_HEADER": "flexarm_pin.config.files",
    "TrajectorySettings": "flexarm_pin.config.files",
    "arm_from_dict": "flexarm_pin.config.arm_file",
    "arm_to_dict": "flexarm_pin.config.arm_file",
    "arm_to_toml": "flexarm_pin.config.arm_file",
    "control_from_dict": "flexarm_pin.config.files",
    "defaulted_keys": "flexarm_pin.config.arm_file",
    "disturbances_from_dict": "flexarm_pin.config.files",
    "end_body_from_table": "flexarm_pin.config.arm_file",
    "initial_from_dict": "flexarm_pin.config.files",
    "instrument_tables": "flexarm_pin.config.arm_file",
    "is_arm_file": "flexarm_pin.config.arm_file",
    "link_from_table": "flexarm_pin.config.arm_file",
    "load_arm": "flexarm_pin.config.arm_file",
    "load_scenario": "flexarm_pin.config.files",
    "read_arm_file": "flexarm_pin.config.arm_file",
    "read_scenario": "flexarm_pin.config.files",
    "read_toml": "flexarm_pin.config.arm_file",
    "scenario_from_dict": "flexarm_pin.config.files",
    "stepping_from_options": "flexarm_pin.config.files",
    "with_arm_file": "flexarm_pin.config.files",
    "with_segments": "flexarm_pin.config.arm_file",
}


__getattr__ = former_paths.moved_names(__name__, _MESSAGE, _MOVED)
