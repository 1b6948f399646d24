"""Deprecated: flexarm_pin.paper moved to flexarm_pin.studies.paper; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.paper moved to flexarm_pin.studies.paper; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.case_result import CLEARLY_BELOW, TASK_TIP_ERROR, max_rel_tip_error  # noqa: E402
from flexarm_pin.studies.continuation import (  # noqa: E402
    CONTINUATION_ERROR,
    CONTINUATION_FACTOR,
    CONTINUATION_GROWTH,
    CONTINUATION_MIN_REFINE,
    CONTINUATION_MIN_STEP,
    CONTINUATION_ON_TRACK,
    CONTINUATION_RETRIES,
    CONTINUATION_RETRY,
    CONTINUATION_RUNGS,
    RUNG_TOLERANCE,
    rung_checkpoint,
)
from flexarm_pin.studies.paper import (  # noqa: E402
    CASES,
    CHECKPOINT,
    DEFAULT_DEGREE,
    KD,
    KD_PD,
    KP,
    PAPER_COEFFICIENTS,
    PAPER_DEGREE,
    PAPER_DISTURBANCES,
    PAPER_MAX_REL_TIP_ERROR_PD,
    PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD,
    RUN_FILES,
    TOLERANCE,
    CaseReport,
    case_path,
    run_case,
)

__all__ = [
    "CASES",
    "CHECKPOINT",
    "CLEARLY_BELOW",
    "CONTINUATION_ERROR",
    "CONTINUATION_FACTOR",
    "CONTINUATION_GROWTH",
    "CONTINUATION_MIN_REFINE",
    "CONTINUATION_MIN_STEP",
    "CONTINUATION_ON_TRACK",
    "CONTINUATION_RETRIES",
    "CONTINUATION_RETRY",
    "CONTINUATION_RUNGS",
    "DEFAULT_DEGREE",
    "KD",
    "KD_PD",
    "KP",
    "PAPER_COEFFICIENTS",
    "PAPER_DEGREE",
    "PAPER_DISTURBANCES",
    "PAPER_MAX_REL_TIP_ERROR_PD",
    "PAPER_MAX_REL_TIP_ERROR_PRESHAPED_PD",
    "RUNG_TOLERANCE",
    "RUN_FILES",
    "TASK_TIP_ERROR",
    "TOLERANCE",
    "CaseReport",
    "case_path",
    "max_rel_tip_error",
    "run_case",
    "rung_checkpoint",
]
