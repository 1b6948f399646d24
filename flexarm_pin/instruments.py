"""Deprecated: flexarm_pin.instruments moved to flexarm_pin.model.instruments; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.instruments moved to flexarm_pin.model.instruments; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.model.arm import (  # noqa: E402
    mount,
)
from flexarm_pin.model.instruments import (  # noqa: E402
    AXES,
    KEYS,
    KINDS,
    UNITS,
    Accelerometer,
    Encoder,
    Instrument,
    Mounted,
    MountedAccelerometer,
    MountedEncoder,
    MountedStrainGauge,
    StrainGauge,
    check_instruments,
    instrument_to_table,
    instruments_from_dict,
)
from flexarm_pin.model.sensors import (  # noqa: E402
    axes_labels,
    instrument_signals,
    units,
)

__all__ = [
    "AXES",
    "KEYS",
    "KINDS",
    "UNITS",
    "Accelerometer",
    "Encoder",
    "Instrument",
    "Mounted",
    "MountedAccelerometer",
    "MountedEncoder",
    "MountedStrainGauge",
    "StrainGauge",
    "axes_labels",
    "check_instruments",
    "instrument_signals",
    "instrument_to_table",
    "instruments_from_dict",
    "mount",
    "units",
]
