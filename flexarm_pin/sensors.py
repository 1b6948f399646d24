"""Deprecated: flexarm_pin.sensors moved to flexarm_pin.model.sensors; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.sensors moved to flexarm_pin.model.sensors; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.arm import (  # noqa: E402
    root_moment_springs,
)
from flexarm_pin.model.sensors import (  # noqa: E402
    PlanarChain,
    kinematic_signals,
    pinocchio_signals,
    planar_chain,
    planar_signals,
    root_moment,
)

__all__ = [
    "PlanarChain",
    "kinematic_signals",
    "pinocchio_signals",
    "planar_chain",
    "planar_signals",
    "root_moment",
    "root_moment_springs",
]
