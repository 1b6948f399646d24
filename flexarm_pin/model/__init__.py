"""The arm: parameters -> URDF -> Pinocchio model, joint torques, dynamics, statics, modes, instruments.

The names of the former module ``flexarm_pin.model`` (now ``flexarm_pin.model.arm``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import importlib
import warnings

_MESSAGE = "flexarm_pin.model moved to flexarm_pin.model.arm; the old path goes in the next release"
_MOVED = {  # the former module's public names -> where each lives now
    "ArmModel": "flexarm_pin.model.arm",
    "DATA_BYTES_PER_NV3": "flexarm_pin.model.arm",
}


def __getattr__(name: str):
    if name in _MOVED:
        warnings.warn(_MESSAGE, DeprecationWarning, stacklevel=2)
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
