"""Deprecated: flexarm_pin.identify_config moved to flexarm_pin.identify.config; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_config moved to flexarm_pin.identify.config; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.arm_keys import (  # noqa: E402
    FITTABLE_GRAVITY_KEYS,
    STANDARD_GRAVITY,
    gravity_from,
)
from flexarm_pin.identify.config import (  # noqa: E402
    FIT_DT,
    FIT_EVALUATIONS,
    FIT_ITERATIONS,
    FIT_KEYS,
    FIT_TOLERANCE,
    INPUTS,
    PREFITS,
    RECORD_KEYS,
    ROLES,
    SENSOR_FITTABLE,
    SENSOR_KEYS,
    SIMULATION_KEYS,
    TOP_KEYS,
    IdentifySpec,
    RecordInput,
    identify_from_dict,
    load_identify,
)
from flexarm_pin.identify.parameters import (  # noqa: E402
    FITTABLE_END_BODY_KEYS,
    FITTABLE_LINK_KEYS,
    FITTABLE_PAYLOAD_KEYS,
    PARAMETER_KEYS,
    FitParameter,
    arm_with,
    tied_links,
)

__all__ = [
    "FITTABLE_END_BODY_KEYS",
    "FITTABLE_GRAVITY_KEYS",
    "FITTABLE_LINK_KEYS",
    "FITTABLE_PAYLOAD_KEYS",
    "FIT_DT",
    "FIT_EVALUATIONS",
    "FIT_ITERATIONS",
    "FIT_KEYS",
    "FIT_TOLERANCE",
    "INPUTS",
    "PARAMETER_KEYS",
    "PREFITS",
    "RECORD_KEYS",
    "ROLES",
    "SENSOR_FITTABLE",
    "SENSOR_KEYS",
    "SIMULATION_KEYS",
    "STANDARD_GRAVITY",
    "TOP_KEYS",
    "FitParameter",
    "IdentifySpec",
    "RecordInput",
    "arm_with",
    "gravity_from",
    "identify_from_dict",
    "load_identify",
    "tied_links",
]
