"""Deprecated: flexarm_pin.modes moved to flexarm_pin.model.modes; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.modes moved to flexarm_pin.model.modes; the old path goes in the next release", DeprecationWarning, stacklevel=2
)

from flexarm_pin.model.modes import (  # noqa: E402
    EQUILIBRIUM_RTOL,
    MOTORS,
    NaturalModes,
    check_motors,
    damping_ratios,
    mode_deflections,
    moving_dofs,
    natural_modes,
)

__all__ = [
    "EQUILIBRIUM_RTOL",
    "MOTORS",
    "NaturalModes",
    "check_motors",
    "damping_ratios",
    "mode_deflections",
    "moving_dofs",
    "natural_modes",
]
