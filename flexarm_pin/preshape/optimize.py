"""Optimal pre-shaping: the cost J of eq. 16 minimized over the coefficients of eq. 17.

parameters -> URDF -> model -> [rigid tau_0 + shaping] -> integrator -> results
                                      ^                        |
                                      +---- this module -------+  (the optimization loop)

``optimize_shaping(problem, method=...)`` runs one of the solvers of ``SOLVERS`` on a
``problem.ShapingProblem`` (J = sum r^2 of its residuals, eq. 16):

* ``"gauss_newton"`` (the default, ``gauss_newton``): Levenberg-Marquardt on Jacobians from
  the linearized dynamics of the arm or of coarser copies of it, Broyden-updated between
  refreshes; the only one that keeps the torques within ``max_torque``.
* ``"least_squares"`` (``scipy_methods``): scipy's trust-region reflective least squares with
  a forward-difference Jacobian, its columns in up to MAX_WORKERS worker processes.
* ``"nelder_mead"`` (``scipy_methods``): scipy Nelder-Mead on J, like the paper's MATLAB fminsearch.

All report every iteration to a progress callback, write a JSON checkpoint after every
iteration (a rerun with the same checkpoint path resumes from its best point; Nelder-Mead
restarts its simplex there) and return a ``ShapingResult``.  What the runs and Jacobians cost
on the paper's arm is in docs/commands/paper.md.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from scipy.optimize import OptimizeResult

from flexarm_pin.errors import ConfigError, SimulationInterrupted
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.preshape.common import (
    MAX_WORKERS,
    Evaluator,
    IterationLog,
    IterationProgress,
    ResidualProblem,
    Solver,
    SolverSettings,
    Tracker,
    resume,
)
from flexarm_pin.preshape.gauss_newton import Linearization, solve_gauss_newton
from flexarm_pin.preshape.problem import FD_TORQUE_STEP, PAPER_WEIGHTS, TORQUE_SLACK, ShapingProblem, check_max_torque
from flexarm_pin.preshape.scipy_methods import (
    LS_EVALUATIONS,
    LS_XTOL,
    SIMPLEX_TORQUE_STEP,
    solve_least_squares,
    solve_nelder_mead,
    trust_region,
)
from flexarm_pin.simulation.results import RunResult

# The solvers by name: each takes (problem, tracker, start, settings) and returns a scipy OptimizeResult.
SOLVERS: dict[str, Solver] = {
    "gauss_newton": solve_gauss_newton,
    "least_squares": solve_least_squares,
    "nelder_mead": solve_nelder_mead,
}
METHODS = tuple(SOLVERS)
BOUNDED_METHODS = ("gauss_newton",)  # the solvers that keep the torques within a problem's max_torque
DEFAULT_TOLERANCE = 1e-3  # relative tolerance on J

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
    "IterationProgress",
    "Linearization",
    "ResidualProblem",
    "ShapingProblem",
    "ShapingResult",
    "Tracker",
    "check_max_torque",
    "optimize_shaping",
    "resume",
    "trust_region",
]


class ShapingResult(OptimizeResult):
    """Result of ``optimize_shaping`` (a ``scipy.optimize.OptimizeResult``).

    Attributes
    ----------
    x : ndarray, (N (n_d + 1),)
        Best coefficients found, flat (motor-major).
    coefficients : ndarray, (N, n_d + 1)
        The same, a_h^(i) per motor in the problem's basis, h lowest first.
    cost : float
        J of eq. 16 at x (inf if no point within the torque bound was found).
    cost_start : float
        J at the first point evaluated in this run (x0 or the checkpoint's).
    status : str
        "converged", "max_evaluations", "stalled", "infeasible", "diverged" or, in the
        ``result`` of the SimulationInterrupted that Ctrl-C raises, "interrupted" (see ``optimize_shaping``).
    success : bool
        True if converged.
    message : str
        The scipy optimizer's message.
    method : str
        The solver's name, one of ``METHODS``.
    basis : str
        The basis name.
    nit, nfev : int
        Iterations and simulations of the problem's arm, resumed runs included.
    jacobians : int
        Gauss-Newton: linearized Jacobians computed in this run.
    trajectory, trajectory_start : RunResult or None
        Gauss-Newton: the problem's runs at x and at the start (None otherwise); the
        search's runs come without the lab signals that need the accelerations
        (``simulate(signals=False)``: ``RunResult.with_signals`` adds them).
    log : tuple[IterationLog, ...]
        One entry per iteration.
    wall_time_s : float
        Wall time of this run (not of earlier, resumed ones), s.
    """


def optimize_shaping(
    problem: ShapingProblem,
    *,
    method: str = "gauss_newton",
    arm: ArmModel | None = None,
    linearization: Linearization | None = None,
    x0=None,
    max_evaluations: int | None = None,
    tolerance: float = DEFAULT_TOLERANCE,
    workers: int = MAX_WORKERS,
    progress: IterationProgress | None = None,
    checkpoint: str | Path | None = None,
    fixed_step_model: bool = False,
    data=None,
    start_run: RunResult | None = None,
) -> ShapingResult:
    """Minimize J (eq. 16) over the pre-shaping coefficients (eq. 17).

    Parameters
    ----------
    problem : ShapingProblem
        With ``max_torque``, only corrections within the bound count (only the ``BOUNDED_METHODS``
        know it: the others are refused).
    method : {"gauss_newton", "least_squares", "nelder_mead"}
        The solver of ``SOLVERS``.
    arm, data : ArmModel, pinocchio.Data, optional
        The problem's arm (built from ``problem.urdf`` if omitted) and, for Gauss-Newton, a
        scratch Data of it (one is created if omitted).
    linearization : Linearization, optional
        Gauss-Newton's Jacobian source; the problem's arm itself by default.
    x0 : array_like, (N (n_d + 1),), optional
        Start; zero (the rigid torques alone) by default.  A checkpoint overrides it.
    max_evaluations : int, optional
        Budget of simulations in this call; each solver's own default (``solve_*``) if omitted.
    tolerance : float
        Relative tolerance on J; what each solver stops on is in its ``solve_*`` function.
    workers : int
        Processes for the finite-difference Jacobian columns (least squares), 0 to MAX_WORKERS.
    progress, checkpoint : callable (IterationLog) -> None, path, optional
        Called, and a JSON file written, after every iteration; an existing checkpoint (of the
        same problem and method) is resumed from.
    fixed_step_model : bool
        Gauss-Newton: iterate on the problem's fixed-step copy (``cheap_problem``) shifted onto
        its own runs; off (the default): every iterate is a run of the problem.
    start_run : RunResult, optional
        Gauss-Newton: the run at x0 if already simulated (still counted in ``nfev``).

    Returns
    -------
    ShapingResult
        The best point evaluated (never a later, worse one), never worse than x0 when x0 is
        within the torque bound.  ``status``: "converged"; "max_evaluations" (budget spent);
        "stalled" (Gauss-Newton: no step along its model lowers J); "infeasible" (no
        correction keeps the torques within ``max_torque``); "diverged" (every start
        diverges).

    Raises
    ------
    SimulationInterrupted
        After Ctrl-C (a KeyboardInterrupt): its ``result`` is the ShapingResult so far, status
        "interrupted" (the checkpoint holds its best point).
    """
    _check_options(problem, method, workers, max_evaluations, tolerance)
    arm = _checked_arm(problem, arm)
    x0 = _checked_x0(problem, x0)
    tracker = Tracker(problem, method, None if checkpoint is None else Path(checkpoint), progress, x0)
    resume(tracker)
    x_start = tracker.x_best
    tracker.start = time.perf_counter()
    workers = workers if method == "least_squares" else 0
    settings = SolverSettings(arm, x0, max_evaluations, tolerance, workers, linearization, fixed_step_model, data, start_run)
    try:
        outcome = SOLVERS[method](problem, tracker, x_start, settings)
    except KeyboardInterrupt as e:  # a simulation's SimulationInterrupted, or Ctrl-C between simulations
        t = e.t if isinstance(e, SimulationInterrupted) else float("nan")
        raise SimulationInterrupted(t, result=_result(problem, method, tracker, None)) from e
    return _result(problem, method, tracker, outcome)


def _check_options(problem: ShapingProblem, method: str, workers, max_evaluations, tolerance) -> None:
    """A ValueError naming the option unless the options of ``optimize_shaping`` are valid for ``problem``."""
    if method not in METHODS:
        raise ConfigError(f"optimizer must be one of {METHODS}, got {method!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or not 0 <= workers <= MAX_WORKERS:
        raise ConfigError(f"workers must be an integer from 0 to {MAX_WORKERS}, got {workers!r}")
    if max_evaluations is not None and (
        isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int) or max_evaluations < 1
    ):
        raise ConfigError(f"max_evaluations must be a positive integer, got {max_evaluations!r}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ConfigError(f"tolerance must be positive, got {tolerance!r}")
    if problem.max_torque is not None and method not in BOUNDED_METHODS:
        raise ConfigError(f"a torque bound (max_torque) needs the gauss_newton optimizer, not {method}")


def _checked_arm(problem: ShapingProblem, arm: ArmModel | None) -> ArmModel:
    arm = ArmModel.from_urdf(problem.urdf) if arm is None else arm
    if arm.urdf != problem.urdf:
        raise ConfigError("arm is not the problem's arm (their URDFs differ)")
    return arm


def _checked_x0(problem: ShapingProblem, x0) -> np.ndarray:
    if x0 is None:
        return np.zeros(problem.n_parameters)
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (problem.n_parameters,) or not np.all(np.isfinite(x0)):
        raise ConfigError(f"x0 must hold {problem.n_parameters} finite coefficients, got shape {np.shape(x0)}")
    return x0


def _result(problem: ShapingProblem, method: str, tracker: Tracker, outcome: OptimizeResult | None) -> ShapingResult:
    """The ShapingResult of a search: the tracker's best point, the solver's outcome as a status (None: interrupted)."""
    if outcome is None:
        status, message = "interrupted", "interrupted by the user"
    elif isinstance(outcome.status, str):
        status, message = outcome.status, str(outcome.message)
    elif outcome.success:
        status, message = "converged", str(outcome.message)
    else:
        status, message = "max_evaluations", str(outcome.message)
    return ShapingResult(
        x=tracker.x_best,
        coefficients=problem.coefficients(tracker.x_best),
        cost=tracker.cost_best,
        cost_start=tracker.cost_start,
        status=status,
        success=status == "converged",
        message=message,
        method=method,
        basis=problem.basis.name,
        nit=len(tracker.log),
        nfev=tracker.nfev,
        jacobians=tracker.jacobians,
        trajectory=tracker.trajectory_best,
        trajectory_start=tracker.trajectory_start,
        log=tuple(tracker.log),
        wall_time_s=time.perf_counter() - tracker.start,
    )
