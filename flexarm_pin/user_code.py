"""Deprecated: flexarm_pin.user_code moved to flexarm_pin.control.user_code; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.user_code moved to flexarm_pin.control.user_code; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.control.user_code import (  # noqa: E402
    PACKAGE_DIR,
    GuardedController,
    UserCodeError,
    file_sha256,
    load_factory,
    parse_spec,
    user_controller,
)

__all__ = [
    "PACKAGE_DIR",
    "GuardedController",
    "UserCodeError",
    "file_sha256",
    "load_factory",
    "parse_spec",
    "user_controller",
]
