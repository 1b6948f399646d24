"""The ``"least_squares"`` and ``"nelder_mead"`` methods of ``optimize.optimize_shaping``: scipy's solvers on J.

* ``"least_squares"``: scipy ``least_squares`` (trust-region reflective) on the residuals r,
  with a forward-difference Jacobian whose columns (one simulation each) run in up to
  MAX_WORKERS worker processes; each worker builds its model and Data once, at start.
* ``"nelder_mead"``: scipy Nelder-Mead on J, like the paper's MATLAB fminsearch.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import OptimizeResult, least_squares, minimize

from flexarm_pin.errors import SimulationDiverged
from flexarm_pin.preshape.common import Evaluator, ResidualProblem, SolverSettings, Tracker
from flexarm_pin.preshape.problem import ShapingProblem

SIMPLEX_TORQUE_STEP = 0.5  # N m: peak torque change of an initial Nelder-Mead simplex edge
LS_EVALUATIONS = 40  # default budget of least-squares residual evaluations (~ iterations; each adds a Jacobian)
LS_XTOL = 1e-10  # relative step below which least squares stops
LS_GTOL = 1e-12  # scipy's gradient test all but off: the decrease of J (ftol = the tolerance) decides convergence
NM_EVALUATIONS_PER_PARAMETER = 300  # default Nelder-Mead budget: this many simulations per coefficient
NM_ITERATIONS_PER_EVALUATION = 10  # its iteration cap, far above the budget: the budget stops it


def solve_least_squares(problem: ShapingProblem, tracker: Tracker, x_start, settings: SolverSettings) -> OptimizeResult:
    """The ``"least_squares"`` solver of the registry: ``trust_region`` with a (parallel) finite-difference Jacobian.

    Budget: LS_EVALUATIONS residual evaluations by default (about one per iteration, Jacobian
    columns not counted).  Stops when a step lowers J by less than ``tolerance`` J (scipy's
    ftol; its xtol is LS_XTOL, tiny: a short step after a rejected one is no sign of convergence).
    """
    evaluator = Evaluator(problem, settings.workers, workspace=problem.workspace(settings.arm))
    try:
        budget = settings.max_evaluations or LS_EVALUATIONS
        return trust_region(problem, evaluator, tracker, x_start, budget, settings.tolerance)
    finally:
        evaluator.close()


def solve_nelder_mead(problem: ShapingProblem, tracker: Tracker, x_start, settings: SolverSettings) -> OptimizeResult:
    """The ``"nelder_mead"`` solver of the registry, in this process.

    Budget: NM_EVALUATIONS_PER_PARAMETER simulations per coefficient by default.  Stops when the
    simplex's J spread is below ``tolerance`` J(x0) and its extent below ``tolerance`` |x|.
    """
    evaluator = Evaluator(problem, 0, workspace=problem.workspace(settings.arm))
    try:
        budget = settings.max_evaluations or NM_EVALUATIONS_PER_PARAMETER * problem.n_parameters
        return nelder_mead(problem, evaluator, tracker, x_start, budget, settings.tolerance)
    finally:
        evaluator.close()


def trust_region(
    problem: ResidualProblem,
    evaluator: Evaluator,
    tracker: Tracker,
    x0,
    max_nfev: int,
    tolerance: float,
    *,
    bounds=None,
    max_iterations: int | None = None,
):
    """scipy's trust-region reflective least squares on the evaluator's residuals, every evaluation tracked.

    ``max_iterations``: stop once the tracker's log (resumed iterations included) holds that many
    (scipy's status -2, "terminated by callback").
    """

    def callback(intermediate_result):
        tracker.iteration()
        if max_iterations is not None and len(tracker.log) >= max_iterations:
            raise StopIteration

    def fun(x):
        try:
            r = evaluator.residuals(x)
        except SimulationDiverged:
            r = np.full(problem.n_residuals, np.inf)  # trf shrinks its trust region
        tracker.evaluated(x, float(r @ r) if np.all(np.isfinite(r)) else np.inf)
        return r

    def jac(x):
        J = evaluator.jacobian(x)
        tracker.nfev += evaluator.jacobian_simulations  # a column that needs no simulation counts none
        return J

    return least_squares(
        fun,
        x0,
        jac=jac,
        method="trf",
        x_scale="jac",
        ftol=tolerance,
        xtol=LS_XTOL,
        gtol=LS_GTOL,
        max_nfev=max_nfev,
        bounds=(-np.inf, np.inf) if bounds is None else bounds,
        callback=callback,
    )


def nelder_mead(problem: ShapingProblem, evaluator: Evaluator, tracker: Tracker, x0, maxfev: int, tolerance: float):
    """scipy's adaptive Nelder-Mead on J, every evaluation tracked; simplex edges of SIMPLEX_TORQUE_STEP peak torque."""

    def cost(x):
        try:
            r = evaluator.residuals(x)
        except SimulationDiverged:
            tracker.evaluated(x, np.inf)
            return np.inf
        c = float(r @ r)
        tracker.evaluated(x, c)
        return c

    # Simplex edges change the peak torque by SIMPLEX_TORQUE_STEP: the same scale in every basis.
    edges = np.tile(SIMPLEX_TORQUE_STEP / problem.peak_correction(), problem.n_motors)
    simplex = np.vstack([x0, x0 + np.diag(edges)])
    scale = max(float(np.max(np.abs(x0))), float(np.max(edges)))
    cost0 = cost(x0)
    return minimize(
        cost,
        x0,
        method="Nelder-Mead",
        callback=lambda intermediate_result: tracker.iteration(),
        options={
            "initial_simplex": simplex,
            "maxfev": maxfev,
            "maxiter": NM_ITERATIONS_PER_EVALUATION * maxfev,
            "adaptive": True,
            "xatol": tolerance * scale,
            "fatol": tolerance * cost0 if np.isfinite(cost0) else 0.0,
        },
    )
