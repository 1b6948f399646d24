"""The arm: parameters -> URDF -> Pinocchio model, joint torques, dynamics, statics, modes, instruments.

The names of the former module ``flexarm_pin.model`` (now ``flexarm_pin.model.arm``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import flexarm_pin.core.former as former_paths

_MESSAGE = "flexarm_pin.model moved to flexarm_pin.model.arm; the old path goes in the next release"
_MOVED = {  # the former module's public names -> where each lives now
    "ArmModel": "flexarm_pin.model.arm",
    "DATA_BYTES_PER_NV3": "flexarm_pin.model.arm",
}


__getattr__ = former_paths.moved_names(__name__, _MESSAGE, _MOVED)
