"""Controllers: torque tables, PD, rigid feedforward torques, desired paths, user code.

The names of the former module ``flexarm_pin.control`` (now ``flexarm_pin.control.controllers`` and its neighbours) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import flexarm_pin.core.former as former_paths

_MESSAGE = "flexarm_pin.control moved to flexarm_pin.control.controllers; the old path goes in the next release"
_MOVED = {  # the former module's public names -> where each lives now
    "ControllerSum": "flexarm_pin.simulation.feedback",
    "FD_STEP": "flexarm_pin.simulation.feedback",
    "FiniteDifferenceGains": "flexarm_pin.simulation.feedback",
    "JointPD": "flexarm_pin.control.controllers",
    "JointReference": "flexarm_pin.control.controllers",
    "REFRESH_CALLS": "flexarm_pin.simulation.feedback",
    "Summable": "flexarm_pin.simulation.feedback",
    "TorqueTable": "flexarm_pin.control.controllers",
    "check_gains": "flexarm_pin.control.controllers",
    "controller_reference": "flexarm_pin.control.controllers",
    "with_feedback_gains": "flexarm_pin.simulation.feedback",
}


__getattr__ = former_paths.moved_names(__name__, _MESSAGE, _MOVED)
