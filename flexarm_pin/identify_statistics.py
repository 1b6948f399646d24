"""Deprecated: flexarm_pin.identify_statistics moved to flexarm_pin.identify.statistics; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_statistics moved to flexarm_pin.identify.statistics; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.records import (  # noqa: E402
    MAD_TO_STD,
    NOISE_DIFFERENCE,
    noise_level,
)
from flexarm_pin.identify.statistics import (  # noqa: E402
    MAX_CORRELATION,
    MAX_RELATIVE_SE,
    NEAR_ZERO,
    STRONG_CORRELATION,
    covariance,
    rms_by_signal,
    statistics,
)

__all__ = [
    "MAD_TO_STD",
    "MAX_CORRELATION",
    "MAX_RELATIVE_SE",
    "NEAR_ZERO",
    "NOISE_DIFFERENCE",
    "STRONG_CORRELATION",
    "covariance",
    "noise_level",
    "rms_by_signal",
    "statistics",
]
