"""Deprecated: flexarm_pin.optimize moved to flexarm_pin.preshape.optimize; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.optimize moved to flexarm_pin.preshape.optimize; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.preshape.common import MAX_WORKERS, Evaluator, IterationLog, ResidualProblem, Tracker, resume  # noqa: E402
from flexarm_pin.preshape.optimize import (  # noqa: E402
    BOUNDED_METHODS,
    DEFAULT_TOLERANCE,
    METHODS,
    SOLVERS,
    ShapingResult,
    optimize_shaping,
)
from flexarm_pin.preshape.problem import FD_TORQUE_STEP, PAPER_WEIGHTS, TORQUE_SLACK, ShapingProblem, check_max_torque  # noqa: E402
from flexarm_pin.preshape.scipy_methods import LS_EVALUATIONS, LS_XTOL, SIMPLEX_TORQUE_STEP, trust_region  # noqa: E402

__all__ = [
    "BOUNDED_METHODS",
    "DEFAULT_TOLERANCE",
    "FD_TORQUE_STEP",
    "LS_EVALUATIONS",
    "LS_XTOL",
    "MAX_WORKERS",
    "METHODS",
    "PAPER_WEIGHTS",
    "SIMPLEX_TORQUE_STEP",
    "SOLVERS",
    "TORQUE_SLACK",
    "Evaluator",
    "IterationLog",
    "ResidualProblem",
    "ShapingProblem",
    "ShapingResult",
    "Tracker",
    "check_max_torque",
    "optimize_shaping",
    "resume",
    "trust_region",
]
