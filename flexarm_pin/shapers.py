"""Deprecated: flexarm_pin.shapers moved to flexarm_pin.design.shapers; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.shapers moved to flexarm_pin.design.shapers; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.design.shapers import (  # noqa: E402
    EI_TOLERANCE,
    EI_ZETA_STEP,
    SHAPERS,
    Shaper,
    ei,
    make_shaper,
    zv,
    zvd,
)

__all__ = [
    "EI_TOLERANCE",
    "EI_ZETA_STEP",
    "SHAPERS",
    "Shaper",
    "ei",
    "make_shaper",
    "zv",
    "zvd",
]
