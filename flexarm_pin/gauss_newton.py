"""Deprecated: flexarm_pin.gauss_newton moved to flexarm_pin.preshape.gauss_newton; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.gauss_newton moved to flexarm_pin.preshape.gauss_newton; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.preshape.gauss_newton import (  # noqa: E402
    CHEAP_DT,
    COARSE_SEGMENTS,
    GN_ACCEPT,
    GN_EVALUATIONS,
    GN_LAMBDA0,
    GN_MAX_LAMBDA,
    GN_XTOL,
    LINEARIZATION_DT,
    MAPPING_ROUNDS,
    Linearization,
    cheap_problem,
)

__all__ = [
    "CHEAP_DT",
    "COARSE_SEGMENTS",
    "GN_ACCEPT",
    "GN_EVALUATIONS",
    "GN_LAMBDA0",
    "GN_MAX_LAMBDA",
    "GN_XTOL",
    "LINEARIZATION_DT",
    "MAPPING_ROUNDS",
    "Linearization",
    "cheap_problem",
]
