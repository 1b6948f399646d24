"""Deprecated: flexarm_pin.identify_prefit moved to flexarm_pin.identify.prefit; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_prefit moved to flexarm_pin.identify.prefit; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.prefit import (  # noqa: E402
    PREFIT_PERIODS,
    PREFIT_PROMINENCE,
    REST_NOISE,
    REST_WINDOW_S,
    modal_prefit,
    prefit_start,
    rest_segment,
    spectrum,
)

__all__ = [
    "PREFIT_PERIODS",
    "PREFIT_PROMINENCE",
    "REST_NOISE",
    "REST_WINDOW_S",
    "modal_prefit",
    "prefit_start",
    "rest_segment",
    "spectrum",
]
