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
    CONSTRAINT_RTOL,
    GN_ACCEPT,
    GN_EVALUATIONS,
    GN_LAMBDA0,
    GN_MAX_LAMBDA,
    GN_UNDAMPED,
    GN_XTOL,
    LDP_ZERO_RESIDUAL,
    LINEARIZATION_DT,
    MAPPING_ROUNDS,
    NNLS_ITERATIONS_PER_COLUMN,
    SCALE_FLOOR,
    Linearization,
    SearchModel,
    cheap_problem,
    gauss_newton,
    solve_gauss_newton,
)

__all__ = [
    "CHEAP_DT",
    "COARSE_SEGMENTS",
    "CONSTRAINT_RTOL",
    "GN_ACCEPT",
    "GN_EVALUATIONS",
    "GN_LAMBDA0",
    "GN_MAX_LAMBDA",
    "GN_UNDAMPED",
    "GN_XTOL",
    "LDP_ZERO_RESIDUAL",
    "LINEARIZATION_DT",
    "MAPPING_ROUNDS",
    "NNLS_ITERATIONS_PER_COLUMN",
    "SCALE_FLOOR",
    "Linearization",
    "SearchModel",
    "cheap_problem",
    "gauss_newton",
    "solve_gauss_newton",
]
