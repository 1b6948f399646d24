"""Deprecated: flexarm_pin.records moved to flexarm_pin.identify.records; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.records moved to flexarm_pin.identify.records; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.records import (  # noqa: E402
    UNITS,
    Record,
    RecordError,
    load_record,
    signal_unit,
    window_slice,
)

__all__ = [
    "UNITS",
    "Record",
    "RecordError",
    "load_record",
    "signal_unit",
    "window_slice",
]
