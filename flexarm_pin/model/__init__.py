"""The arm: parameters -> URDF -> Pinocchio model, joint torques, dynamics, statics, modes, instruments.

The names of the former module ``flexarm_pin.model`` (now ``flexarm_pin.model.arm``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import importlib
import warnings

_MOVED = (  # the former module's public names
    "ArmModel",
    "DATA_BYTES_PER_NV3",
)


def __getattr__(name: str):
    if name in _MOVED:
        warnings.warn(
            "flexarm_pin.model moved to flexarm_pin.model.arm; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("flexarm_pin.model.arm"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
