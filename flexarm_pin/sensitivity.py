"""Deprecated: flexarm_pin.sensitivity moved to flexarm_pin.simulation.sensitivity; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.sensitivity moved to flexarm_pin.simulation.sensitivity; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.sensitivity import (  # noqa: E402
    end_sensitivities,
)

__all__ = [
    "end_sensitivities",
]
