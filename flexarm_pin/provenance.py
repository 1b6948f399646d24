"""Deprecated: flexarm_pin.provenance moved to flexarm_pin.core.provenance; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.provenance moved to flexarm_pin.core.provenance; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.core.provenance import (  # noqa: E402
    code_fingerprint,
    command_line,
    markdown,
    provenance,
    set_command_line,
    versions,
)

__all__ = [
    "code_fingerprint",
    "command_line",
    "markdown",
    "provenance",
    "set_command_line",
    "versions",
]
