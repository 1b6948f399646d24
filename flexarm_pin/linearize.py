"""Deprecated: flexarm_pin.linearize moved to flexarm_pin.design.linear; the old path goes in the next release."""

import sys
import types
import warnings

warnings.warn(
    "flexarm_pin.linearize moved to flexarm_pin.design.linear; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.design.linear import (  # noqa: E402
    CONTROL_EXTRA,
    DEFAULT_OUTPUTS,
    EQUILIBRIUM_ATOL,
    OUTPUTS,
    LinearModel,
    check_outputs,
    linearize,
    motor_configuration,
    output_map,
    state_names,
    with_motor_pd,
)
from flexarm_pin.model.dynamics import (  # noqa: E402
    holding_torques,
)

__all__ = [
    "CONTROL_EXTRA",
    "DEFAULT_OUTPUTS",
    "EQUILIBRIUM_ATOL",
    "OUTPUTS",
    "LinearModel",
    "check_outputs",
    "holding_torques",
    "linearize",
    "motor_configuration",
    "output_map",
    "state_names",
    "with_motor_pd",
]


class _CallableModule(types.ModuleType):
    """Importing ``flexarm_pin.linearize`` makes the package's ``linearize`` attribute this module:
    calling it still calls the function."""

    def __call__(self, *args, **kwargs):
        return linearize(*args, **kwargs)


sys.modules[__name__].__class__ = _CallableModule
