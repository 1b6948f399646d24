"""What every pre-shaping solver shares: the residual problem it sees, the tracker of its evaluations
(best point, iteration log, checkpoints, progress) and the evaluator of residuals and
finite-difference Jacobians (in worker processes if asked).

Used by the solvers of ``preshape.optimize`` and by ``identify`` (whose fit is a residual problem too).
"""

from __future__ import annotations

import json
import multiprocessing
import signal
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.errors import ConfigError, SimulationDiverged
from flexarm_pin.simulation.results import RunResult

MAX_WORKERS = 2  # a 2 x 99 arm's Pinocchio Data is ~0.27 GB per process


class ResidualProblem(Protocol):
    """What ``Evaluator`` and ``Tracker`` need of a least-squares problem (``ShapingProblem``,
    ``identify.IdentifyProblem``): residuals r(x), their finite-difference steps, a fingerprint."""

    @property
    def n_residuals(self) -> int: ...

    def workspace(self) -> Any:
        """Process-local scratch space (a model and its Data), built once in each worker process."""
        ...

    def evaluate(self, workspace: Any, x: Any, /) -> np.ndarray:
        """r(x), (n_residuals,), with this process's workspace; raises SimulationDiverged or SimulationInterrupted."""
        ...

    def fd_steps(self) -> np.ndarray: ...

    def fingerprint(self) -> str: ...


@dataclass(frozen=True)
class IterationLog:
    """One optimizer iteration."""

    iteration: int  # 1-based, counting across resumed runs
    cost: float  # J at the iterate (least squares) or the best simplex vertex (Nelder-Mead)
    nfev: int  # simulations so far, Jacobian columns included
    elapsed_s: float  # wall time since the start of this run, s


IterationProgress = Callable[[IterationLog], None]


@dataclass
class Tracker:
    """Counts simulations, keeps the best point and the log, writes checkpoints."""

    problem: ResidualProblem
    method: str
    checkpoint: Path | None
    progress: IterationProgress | None
    x_best: np.ndarray
    fingerprint: str = field(init=False, default="")  # of the problem, recorded in the checkpoint
    cost_best: float = np.inf
    cost_start: float = np.nan  # J at the first point evaluated in this run
    trajectory_start: RunResult | None = None  # its run (Gauss-Newton)
    trajectory_best: RunResult | None = None  # the run of x_best (Gauss-Newton)
    nfev: int = 0
    jacobians: int = 0  # Gauss-Newton: linearized Jacobians computed
    log: list = field(default_factory=list)
    start: float = 0.0

    def __post_init__(self) -> None:
        self.fingerprint = self.problem.fingerprint()

    def evaluated(self, x: np.ndarray, cost: float, trajectory: RunResult | None = None) -> None:
        if np.isnan(self.cost_start):  # the first point of this run (a resumed run counts on from its checkpoint's nfev)
            self.cost_start, self.trajectory_start = cost, trajectory
        self.nfev += 1
        if cost < self.cost_best:
            self.cost_best, self.x_best, self.trajectory_best = cost, np.array(x, dtype=float), trajectory

    def iteration(self, cost: float | None = None) -> None:
        cost = self.cost_best if cost is None else cost
        entry = IterationLog(len(self.log) + 1, cost, self.nfev, time.perf_counter() - self.start)
        self.log.append(entry)
        if self.checkpoint is not None:
            state = {
                "fingerprint": self.fingerprint,
                "method": self.method,
                "x": self.x_best.tolist(),
                "cost": self.cost_best,
                "nfev": self.nfev,
                "log": [asdict(e) for e in self.log],
            }
            write_text_atomic(self.checkpoint, json.dumps(state))
        if self.progress is not None:
            self.progress(entry)


def resume(tracker: Tracker) -> None:
    """Load ``tracker.checkpoint`` into the tracker if it exists; a foreign one is a ValueError."""
    path = tracker.checkpoint
    if path is None or not path.exists():
        return
    try:
        state = json.loads(path.read_text())
        x = np.array(state["x"], dtype=float)
        log = [IterationLog(**e) for e in state["log"]]
        nfev, cost, fingerprint, method = int(state["nfev"]), float(state["cost"]), state["fingerprint"], state["method"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"cannot resume from checkpoint {path}: {e}") from e
    if fingerprint != tracker.fingerprint or method != tracker.method or x.shape != tracker.x_best.shape:
        raise ConfigError(f"checkpoint {path} belongs to another problem or optimizer: delete it to start afresh")
    tracker.x_best, tracker.cost_best, tracker.nfev, tracker.log = x, cost, nfev, log


# ------------------------------------------------------------------ worker processes

# fork: no re-import of the caller's main module (scripts need no __main__ guard) and a fast start;
# the workers build their own Data and never touch the parent's.
START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
_WORKER: tuple[ResidualProblem, object] | None = None


def _init_worker(problem: ResidualProblem) -> None:
    global _WORKER
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and stops the pool
    _WORKER = (problem, problem.workspace())  # e.g. the one Data of this process, built once


def _worker_residuals(x: np.ndarray) -> np.ndarray:
    assert _WORKER is not None, "_init_worker runs first in every worker"
    problem, workspace = _WORKER
    return problem.evaluate(workspace, x)


class Evaluator:
    """Residuals and their forward-difference Jacobian; columns in worker processes if any.

    ``workspace`` is this process's scratch space (``problem.workspace()`` if omitted).
    """

    def __init__(self, problem: ResidualProblem, workers: int, *, workspace: object = None):
        self.problem = problem
        self.workspace = problem.workspace() if workspace is None else workspace
        self.steps = problem.fd_steps()
        self.pool = None
        if workers > 1:
            self.pool = ProcessPoolExecutor(
                max_workers=workers,
                mp_context=multiprocessing.get_context(START_METHOD),
                initializer=_init_worker,
                initargs=(problem,),
            )
        self._last: tuple[bytes, np.ndarray] | None = None
        self.jacobian_simulations = 0  # simulations the last ``jacobian`` ran (one per column here)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        key = np.asarray(x, dtype=float).tobytes()
        if self._last is None or self._last[0] != key:
            self._last = (key, self.problem.evaluate(self.workspace, x))
        return self._last[1]

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        """Forward differences dr/dx, (n_residuals, len(x)); x must evaluate without diverging."""
        r0 = self.residuals(x)
        if not np.all(np.isfinite(r0)):
            raise SimulationDiverged(float("nan"), "the Jacobian's base point diverges")
        points = [x + h * e for h, e in zip(self.steps, np.eye(len(x)), strict=True)]
        columns = self.evaluate_points(points)
        self.jacobian_simulations = len(points)
        return np.stack([(c - r0) / h for c, h in zip(columns, self.steps, strict=True)], axis=1)

    def evaluate_points(self, points: list[np.ndarray]) -> list[np.ndarray]:
        """r at each of ``points``, in order: in the worker processes if any, else here."""
        if self.pool is None:
            return [self.problem.evaluate(self.workspace, p) for p in points]
        return list(self.pool.map(_worker_residuals, points))


@dataclass(frozen=True, eq=False)
class SolverSettings:
    """What ``optimize_shaping`` hands every solver besides the problem, the tracker and the start (see its parameters)."""

    arm: Any  # ArmModel: the problem's arm, with this process's model
    x0: np.ndarray  # the caller's start (before a checkpoint moved it), checked
    max_evaluations: int | None  # None: the solver's own default budget
    tolerance: float
    workers: int = 0
    linearization: Any = None  # gauss_newton.Linearization or None
    fixed_step_model: bool = False
    data: object = None  # scratch Data of ``arm``, or None
    start_run: RunResult | None = None  # the run at x0 if already simulated


Solver = Callable[[Any, Tracker, np.ndarray, SolverSettings], Any]  # (problem, tracker, start, settings) -> OptimizeResult
