"""Controllers: torque tables, PD, rigid feedforward torques, desired paths, user code.

The names of the former module ``flexarm_pin.control`` (now ``flexarm_pin.control.controllers``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import importlib
import warnings

_MOVED = (  # the former module's public names
    "ControllerSum",
    "FD_STEP",
    "FiniteDifferenceGains",
    "JointPD",
    "JointReference",
    "REFRESH_CALLS",
    "Summable",
    "TorqueTable",
    "check_gains",
    "controller_reference",
    "with_feedback_gains",
)


def __getattr__(name: str):
    if name in _MOVED:
        warnings.warn(
            "flexarm_pin.control moved to flexarm_pin.control.controllers; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("flexarm_pin.control.controllers"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
