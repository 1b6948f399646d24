"""Deprecated: flexarm_pin.identify_outputs moved to flexarm_pin.identify.outputs; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_outputs moved to flexarm_pin.identify.outputs; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.outputs import (  # noqa: E402
    CHECKPOINT,
    identify_to_dir,
)

__all__ = [
    "CHECKPOINT",
    "identify_to_dir",
]
