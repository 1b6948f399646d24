"""Deprecated: flexarm_pin.stepper_kernels moved to flexarm_pin.simulation.stepper_kernels;
the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.stepper_kernels moved to flexarm_pin.simulation.stepper_kernels; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.stepper_kernels import (  # noqa: E402
    NON_FINITE,
    RUNAWAY,
    correct,
    friction_vector,
    lagrange_weights,
    predict,
    push,
    push_history,
    record_sample,
    stiff_terms,
)

__all__ = [
    "NON_FINITE",
    "RUNAWAY",
    "correct",
    "friction_vector",
    "lagrange_weights",
    "predict",
    "push",
    "push_history",
    "record_sample",
    "stiff_terms",
]
