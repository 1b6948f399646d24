"""Identification: fit arm and sensor parameters to measured records.

The names of the former module ``flexarm_pin.identify`` (now ``flexarm_pin.identify.fitting`` and its neighbours) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import flexarm_pin.core.former as former_paths

_MESSAGE = "flexarm_pin.identify moved to flexarm_pin.identify.fitting; the old path goes in the next release"
_MOVED = {  # the former module's public names -> where each lives now
    "CHECK_TOL": "flexarm_pin.identify.fitting",
    "FD_STEP": "flexarm_pin.identify.problem",
    "IdentifyProblem": "flexarm_pin.identify.problem",
    "IdentifyResult": "flexarm_pin.identify.problem",
    "MIN_NOISE_SAMPLES": "flexarm_pin.identify.problem",
    "SHIFT_LIMIT": "flexarm_pin.identify.fitting",
    "TRIAL_POINTS": "flexarm_pin.identify.fitting",
    "discretization_check": "flexarm_pin.identify.fitting",
    "distinct_minima": "flexarm_pin.identify.fitting",
    "diverged_message": "flexarm_pin.identify.fitting",
    "fit": "flexarm_pin.identify.fitting",
    "fit_starts": "flexarm_pin.identify.fitting",
    "latin_hypercube": "flexarm_pin.identify.fitting",
    "record_noise": "flexarm_pin.identify.problem",
    "run_record": "flexarm_pin.identify.problem",
    "signal_of": "flexarm_pin.identify.problem",
}


__getattr__ = former_paths.moved_names(__name__, _MESSAGE, _MOVED)
