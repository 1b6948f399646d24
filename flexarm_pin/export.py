"""Deprecated: flexarm_pin.export moved to flexarm_pin.report.export; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.export moved to flexarm_pin.report.export; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.report.export import (  # noqa: E402
    FORMATS,
    SIGNALS,
    UNIT_TOKENS,
    csv_columns,
    export_csv,
    export_mat,
    export_run,
    read_arrays,
)

__all__ = [
    "FORMATS",
    "SIGNALS",
    "UNIT_TOKENS",
    "csv_columns",
    "export_csv",
    "export_mat",
    "export_run",
    "read_arrays",
]
