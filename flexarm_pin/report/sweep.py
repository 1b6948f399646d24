"""Deprecated: flexarm_pin.report.sweep moved to flexarm_pin.studies.sweep.plots; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.report.sweep moved to flexarm_pin.studies.sweep.plots; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.sweep.plots import (  # noqa: E402
    plot_study,
)

__all__ = [
    "plot_study",
]
