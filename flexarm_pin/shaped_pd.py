"""Deprecated: flexarm_pin.shaped_pd moved to flexarm_pin.studies.shaped_pd; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.shaped_pd moved to flexarm_pin.studies.shaped_pd; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.shaped_pd import (  # noqa: E402
    shaped_pd_run,
    zvd_design,
)

__all__ = [
    "shaped_pd_run",
    "zvd_design",
]
