"""Deprecated: flexarm_pin.sensor_kernels moved to flexarm_pin.model.sensor_kernels; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.sensor_kernels moved to flexarm_pin.model.sensor_kernels; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.sensor_kernels import (  # noqa: E402
    planar_signals,
)

__all__ = [
    "planar_signals",
]
