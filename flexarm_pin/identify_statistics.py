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
    ANDREWS_BARTLETT,
    MAX_CORRELATION,
    MAX_RELATIVE_SE,
    NEAR_ZERO,
    PREWHITEN_CAP,
    STRONG_CORRELATION,
    WHITE_LAG1,
    covariance,
    hac_covariance,
    hac_lags,
    lag1_autocorrelation,
    rms_by_signal,
    statistics,
    whiteness,
)

__all__ = [
    "ANDREWS_BARTLETT",
    "MAD_TO_STD",
    "MAX_CORRELATION",
    "MAX_RELATIVE_SE",
    "NEAR_ZERO",
    "NOISE_DIFFERENCE",
    "PREWHITEN_CAP",
    "STRONG_CORRELATION",
    "WHITE_LAG1",
    "covariance",
    "hac_covariance",
    "hac_lags",
    "lag1_autocorrelation",
    "noise_level",
    "rms_by_signal",
    "statistics",
    "whiteness",
]
