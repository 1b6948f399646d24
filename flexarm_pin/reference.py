"""Deprecated: flexarm_pin.reference moved to flexarm_pin.simulation.reference; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.reference moved to flexarm_pin.simulation.reference; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.simulation.reference import (  # noqa: E402
    simulate_reference,
)

__all__ = [
    "simulate_reference",
]
