"""Deprecated: flexarm_pin.shaping moved to flexarm_pin.preshape.shaping; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.shaping moved to flexarm_pin.preshape.shaping; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.preshape.shaping import (  # noqa: E402
    BASES,
    SPLINE_ORDER,
    Basis,
    BSplineBasis,
    LegendreBasis,
    MonomialBasis,
    make_basis,
    welch_window,
)

__all__ = [
    "BASES",
    "SPLINE_ORDER",
    "BSplineBasis",
    "Basis",
    "LegendreBasis",
    "MonomialBasis",
    "make_basis",
    "welch_window",
]
