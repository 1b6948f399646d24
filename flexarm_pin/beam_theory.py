"""Deprecated: flexarm_pin.beam_theory moved to flexarm_pin.validation.beam_theory; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.beam_theory moved to flexarm_pin.validation.beam_theory; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.validation.beam_theory import (  # noqa: E402
    ELASTICA_METHODS,
    CantileverModes,
    ElasticaResult,
    cantilever_frequencies,
    cantilever_modes,
    elastica_end_moment,
    elastica_tip_force,
)

__all__ = [
    "ELASTICA_METHODS",
    "CantileverModes",
    "ElasticaResult",
    "cantilever_frequencies",
    "cantilever_modes",
    "elastica_end_moment",
    "elastica_tip_force",
]
