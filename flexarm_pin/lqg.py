"""Deprecated: flexarm_pin.lqg moved to flexarm_pin.design.lqg; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.lqg moved to flexarm_pin.design.lqg; the old path goes in the next release", DeprecationWarning, stacklevel=2
)

from flexarm_pin.design.lqg import (  # noqa: E402
    MARGINAL,
    MEASURED,
    RANK_TOL,
    LQGController,
    LQGDesign,
    LQGDesignError,
    design_lqg,
    reference_states,
    unseen_modes,
)

__all__ = [
    "MARGINAL",
    "MEASURED",
    "RANK_TOL",
    "LQGController",
    "LQGDesign",
    "LQGDesignError",
    "design_lqg",
    "reference_states",
    "unseen_modes",
]
