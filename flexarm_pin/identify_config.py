"""Deprecated: flexarm_pin.identify_config moved to flexarm_pin.identify.config; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.identify_config moved to flexarm_pin.identify.config; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.config import (  # noqa: E402
    FIT_DT,
    FIT_EVALUATIONS,
    FIT_KEYS,
    FIT_TOLERANCE,
    FITTABLE_END_BODY_KEYS,
    FITTABLE_LINK_KEYS,
    FITTABLE_PAYLOAD_KEYS,
    INPUTS,
    PARAMETER_KEYS,
    PREFITS,
    RECORD_KEYS,
    SENSOR_FITTABLE,
    SENSOR_KEYS,
    SIMULATION_KEYS,
    TOP_KEYS,
    FitParameter,
    IdentifySpec,
    RecordInput,
    arm_with,
    identify_from_dict,
    load_identify,
    tied_links,
)

__all__ = [
    "FITTABLE_END_BODY_KEYS",
    "FITTABLE_LINK_KEYS",
    "FITTABLE_PAYLOAD_KEYS",
    "FIT_DT",
    "FIT_EVALUATIONS",
    "FIT_KEYS",
    "FIT_TOLERANCE",
    "INPUTS",
    "PARAMETER_KEYS",
    "PREFITS",
    "RECORD_KEYS",
    "SENSOR_FITTABLE",
    "SENSOR_KEYS",
    "SIMULATION_KEYS",
    "TOP_KEYS",
    "FitParameter",
    "IdentifySpec",
    "RecordInput",
    "arm_with",
    "identify_from_dict",
    "load_identify",
    "tied_links",
]
