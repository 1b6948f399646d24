"""Deprecated: flexarm_pin.sensor_model moved to flexarm_pin.identify.sensor_model; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.sensor_model moved to flexarm_pin.identify.sensor_model; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.identify.sensor_model import (  # noqa: E402
    SENSOR_MODEL_KEYS,
    SensorModel,
    sensor_model_of,
    sensor_models_from_dict,
    sensor_models_toml,
)

__all__ = [
    "SENSOR_MODEL_KEYS",
    "SensorModel",
    "sensor_model_of",
    "sensor_models_from_dict",
    "sensor_models_toml",
]
