"""Identification: fit arm and sensor parameters to measured records.

The names of the former module ``flexarm_pin.identify`` (now ``flexarm_pin.identify.fitting``) are still
importable from here, with a DeprecationWarning, for one release.
"""

from __future__ import annotations

import importlib
import warnings

_MOVED = (  # the former module's public names
    "CHECK_TOL",
    "FD_STEP",
    "IdentifyProblem",
    "IdentifyResult",
    "MIN_NOISE_SAMPLES",
    "SHIFT_LIMIT",
    "TRIAL_POINTS",
    "discretization_check",
    "distinct_minima",
    "diverged_message",
    "fit",
    "fit_starts",
    "latin_hypercube",
    "record_noise",
    "run_record",
    "signal_of",
)


def __getattr__(name: str):
    if name in _MOVED:
        warnings.warn(
            "flexarm_pin.identify moved to flexarm_pin.identify.fitting; the old path goes in the next release",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(importlib.import_module("flexarm_pin.identify.fitting"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
