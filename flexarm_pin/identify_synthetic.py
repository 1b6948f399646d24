"""Deprecated: flexarm_pin.identify_synthetic moved to flexarm_pin.identify.synthetic; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_synthetic moved to flexarm_pin.identify.synthetic; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.synthetic import (  # noqa: E402
    RECORD_TOL,
    rest_to_rest,
    synthetic_record,
    write_record,
)

__all__ = [
    "RECORD_TOL",
    "rest_to_rest",
    "synthetic_record",
    "write_record",
]
