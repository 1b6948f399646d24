"""Deprecated: flexarm_pin.results moved to flexarm_pin.simulation.results; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.results moved to flexarm_pin.simulation.results; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.results import (  # noqa: E402
    IN_MEMORY,
    JOINT_FIELDS,
    KEPT,
    NPZ_KEYS,
    RECORD_FIELDS,
    SAVE_MODES,
    SIGNALS,
    STEPPING_META_KEYS,
    RunResult,
)

__all__ = [
    "IN_MEMORY",
    "JOINT_FIELDS",
    "KEPT",
    "NPZ_KEYS",
    "RECORD_FIELDS",
    "SAVE_MODES",
    "SIGNALS",
    "STEPPING_META_KEYS",
    "RunResult",
]
