"""Deprecated: flexarm_pin.fileio moved to flexarm_pin.core.fileio; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.fileio moved to flexarm_pin.core.fileio; the old path goes in the next release", DeprecationWarning, stacklevel=2
)

from flexarm_pin.core.fileio import (  # noqa: E402
    read_csv_table,
    write_bytes_atomic,
    write_text_atomic,
)

__all__ = [
    "read_csv_table",
    "write_bytes_atomic",
    "write_text_atomic",
]
