"""Optimal pre-shaping: the cost J of eq. 16 minimized over the coefficients of eq. 17.

parameters -> URDF -> model -> [rigid tau_0 + shaping] -> integrator -> results
                                      ^                        |
                                      +---- this module -------+  (the optimization loop)

A ``ShapingProblem`` fixes everything but the coefficients a_h^(i): the arm (its
URDF), the sample grid on [0, t_f + extension], tau_0, the desired link ends
x_d and the weights R.  Each evaluation simulates the arm without disturbances
under tau_0 + w(t) sum_h a_h p_h(t) and compares the link ends with x_d:

    J = 1/2 int_0^{t_f + ext} e^T R e dt,  e = x - x_d = (elbow, tip) actual minus desired   (eq. 16)

discretized by the trapezoidal rule on the samples, so that J = sum r^2 with
residuals r_k = sqrt(R w_k / 2) e_k (w_k the trapezoid weights, dt inside, dt/2 at the ends).
The runs use the integrator's defaults (adaptive steps) unless the problem's
``stepping`` says otherwise.  The adaptive step sequence moves with
the coefficients, which adds noise to a finite-difference Jacobian: on the
paper's arm its columns agree with central differences to 2e-5 .. 4e-4
(relative), against 1e-6 with fixed steps, which is ample for Gauss-Newton;
fixed 1 ms BDF2 steps, in turn, put the link ends 1.1 mm off (adaptive: 0.01 mm).

Optimizers, behind ``optimize_shaping(problem, method=...)``:

* ``"gauss_newton"`` (the default): Levenberg-Marquardt whose Jacobians come from
  the linearized dynamics (``sensitivity``, Pinocchio's ABA derivatives) of the
  arm or of coarser copies of it (``Linearization``: 2 x 20 and 2 x 30 rods,
  extrapolated in 1/n), Broyden-updated between refreshes; its iterates are runs
  of the problem (optionally of a fixed-step copy, ``cheap_problem``, shifted onto
  the problem's own runs: ``fixed_step_model``).  Optional torque bounds
  (``max_torque``) are linear in the coefficients; each step solves its bounded
  least-squares subproblem as a least-distance program (NNLS).  Measured on the
  paper's 2 x 99 arm: a Jacobian costs about 2 simulation walls (finite
  differences: one per coefficient, 27 and 35) and agrees with the
  finite-difference one to 1.1 % (Frobenius, linear case at tau_0); the 2 x 30
  arm alone gives 2.7 %, 2 x 10 7.6 %.
* ``"least_squares"``: scipy ``least_squares`` (trust-region reflective) on r,
  with a forward-difference Jacobian whose columns (one simulation each) run
  in up to two worker processes.  A Pinocchio Data for the 2 x 99 arm holds
  about 0.27 GB (``model.DATA_BYTES_PER_NV3``), so each worker builds its model and Data once, at start.
* ``"nelder_mead"``: scipy Nelder-Mead on J, like the paper's MATLAB fminsearch.

All report every iteration to a progress callback, write a JSON checkpoint
after every iteration (a rerun with the same checkpoint path resumes from its
best point; Nelder-Mead restarts its simplex there) and return a
``ShapingResult``.
"""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import signal
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from scipy.optimize import OptimizeResult, least_squares, minimize

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.rigid import rigid_torques
from flexarm_pin.control.trajectories import TipPath, ends_desired
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.preshape.shaping import Basis
from flexarm_pin.simulation.integrate import SimulationDiverged, sample_times, simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Stepping, check_stepping

if TYPE_CHECKING:
    from flexarm_pin.preshape.gauss_newton import Linearization

PAPER_WEIGHTS = (10.0, 10.0, 100.0, 100.0)  # R = diag(R11, R22, R33, R44), 1/(m^2 s): elbow x, y; tip x, y
METHODS = ("gauss_newton", "least_squares", "nelder_mead")
FD_TORQUE_STEP = 1e-6  # N m: peak torque change of a finite-difference step, ~sqrt(eps) of the torques
SIMPLEX_TORQUE_STEP = 0.5  # N m: peak torque change of an initial Nelder-Mead simplex edge
MAX_WORKERS = 2  # a 2 x 99 arm's Pinocchio Data is ~0.27 GB per process
LS_EVALUATIONS = 40  # default budget of least-squares residual evaluations (~ iterations; each adds a Jacobian)
LS_XTOL = 1e-10  # relative step below which least squares stops
TORQUE_SLACK = 1e-9  # N m: a torque this far beyond max_torque still counts as within it (round-off)


@dataclass(frozen=True, eq=False)
class ShapingProblem:
    """The optimal control problem of eqs. 16-17 with everything fixed but the coefficients.

    Build it with ``ShapingProblem.from_path``.  Coefficient vectors x are flat,
    motor-major: ``x.reshape(N, n_d + 1)[i]`` are the a_h^(i) of motor i.
    """

    urdf: str  # the arm, rebuilt from it in worker processes
    t: np.ndarray  # (K,), s, uniform samples on [0, t_f + extension]
    tau_rigid: np.ndarray  # (K, N), N m, tau_0 of eq. 17
    ends_desired: np.ndarray  # (K, N, 2), m, x_d of eq. 16
    basis: Basis
    weights: np.ndarray  # (2N,), R diagonal for (x, y) of every link end, base to tip
    output_dt: float  # s, spacing of t
    stepping: Stepping | None = None  # of integrate.simulate; None: its default
    max_torque: np.ndarray | None = None  # (N,), N m: bound on |tau_i(t)| of the pre-shaped torques; None: none

    @classmethod
    def from_path(
        cls,
        arm: ArmModel,
        path: TipPath,
        basis: Basis,
        *,
        weights=PAPER_WEIGHTS,
        output_dt: float = 1e-3,
        stepping: Stepping | None = None,
        max_torque=None,
    ) -> ShapingProblem:
        """The problem for ``arm`` following ``path`` (eqs. 20-22), corrections in ``basis``.

        Parameters
        ----------
        arm : ArmModel
            A two-link arm.
        path : TipPath
            Desired tip path; J is integrated over [0, path.duration].
        basis : Basis
            Interpolation functions of eq. 17; its t_f must be the path's.
        weights : array_like, shape (4,)
            Diagonal of R, 1/(m^2 s) (the paper: 10, 10, 100, 100).
        output_dt : float
            Sampling of the link ends in J, s.
        stepping : stepping.Fixed or stepping.Adaptive, optional
            For ``integrate.simulate``; its default otherwise.
        max_torque : array_like, shape (N,), optional
            Bound on the peak |tau_i| of each pre-shaped torque (eq. 17), N m.
        """
        if not np.isclose(basis.t_f, path.t_f, rtol=1e-12, atol=0.0):
            raise ValueError(f"basis t_f = {basis.t_f} s differs from the path's t_f = {path.t_f} s")
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (2 * arm.n_motors,) or not np.all(np.isfinite(weights)) or np.any(weights < 0):
            raise ValueError(f"weights must be {2 * arm.n_motors} finite non-negative numbers, got {weights.tolist()}")
        if stepping is not None:
            check_stepping(stepping)
        t = sample_times(path.duration, output_dt)
        return cls(
            arm.urdf, t, rigid_torques(arm, path, t), ends_desired(path, t), basis, weights, output_dt, stepping,
            check_max_torque(max_torque, arm.n_motors),
        )  # fmt: skip

    @property
    def n_motors(self) -> int:
        return self.tau_rigid.shape[1]

    @property
    def n_parameters(self) -> int:
        return self.n_motors * self.basis.size

    def coefficients(self, x) -> np.ndarray:
        """Flat x -> a_h^(i), (N, n_d + 1)."""
        x = np.asarray(x, dtype=float)
        if x.shape != (self.n_parameters,):
            raise ValueError(f"x must have shape ({self.n_parameters},), got {x.shape}")
        return x.reshape(self.n_motors, self.basis.size)

    def torques(self, x) -> np.ndarray:
        """Pre-shaped torques tau_0 + w sum_h a_h p_h at the samples (eq. 17), (K, N), N m."""
        return self.tau_rigid + self.basis.correction(self.t, self.coefficients(x))

    def simulate(self, arm: ArmModel, x, *, data=None, signals: bool = True) -> RunResult:
        """The open-loop run under ``torques(x)``, no disturbances, sampled on ``t``; ``data``, ``signals`` as in ``simulate``."""
        table = TorqueTable(self.t, self.torques(x))
        return simulate(
            arm, table, duration=self.t[-1], output_dt=self.output_dt, stepping=self.stepping, data=data, signals=signals
        )

    def residual_scale(self) -> np.ndarray:
        """sqrt(R w_k / 2) per sample and link-end coordinate, (K, 2N): r = scale (x - x_d)."""
        w = np.full(len(self.t), self.output_dt)
        w[[0, -1]] *= 0.5
        return np.sqrt(0.5 * w[:, None] * self.weights[None, :])

    def residuals_of(self, ends) -> np.ndarray:
        """r = sqrt(R w_k / 2) (x_k - x_d,k) for link ends (K, N, 2), flat (K * 2N,); J = sum r^2."""
        ends = np.asarray(ends, dtype=float)
        if ends.shape != self.ends_desired.shape:
            raise ValueError(f"ends must have shape {self.ends_desired.shape}, got {ends.shape}")
        return (self.residual_scale() * (ends - self.ends_desired).reshape(len(self.t), -1)).ravel()

    def jacobian_of(self, end_sensitivities) -> np.ndarray:
        """dr/dx (K * 2N, P) from d(link ends)/dx (K, N, 2, P)."""
        k, p = len(self.t), self.n_parameters
        return (self.residual_scale()[:, :, None] * np.reshape(end_sensitivities, (k, -1, p))).reshape(-1, p)

    def torque_jacobian(self) -> np.ndarray:
        """d tau / dx at the samples, (K, N, P), N m per unit of x (the torques are affine in x, eq. 17)."""
        unit = self.basis.correction(self.t, np.eye(self.basis.size))  # (K, n_d + 1)
        out = np.zeros((len(self.t), self.n_motors, self.n_parameters))
        for i in range(self.n_motors):
            out[:, i, i * self.basis.size : (i + 1) * self.basis.size] = unit
        return out

    def torque_constraints(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The bound |tau_i(t_k)| <= max_torque_i as G x <= g over the samples, or None without a bound."""
        if self.max_torque is None:
            return None
        c = self.torque_jacobian().reshape(-1, self.n_parameters)
        tau0, bound = self.tau_rigid.ravel(), np.tile(self.max_torque, len(self.t))
        return np.vstack([c, -c]), np.concatenate([bound - tau0, bound + tau0])

    def torque_excess(self, x) -> float:
        """max_k,i (|tau_i(t_k)| - max_torque_i), N m (<= 0 within the bound; -inf without one)."""
        if self.max_torque is None:
            return -np.inf
        return float(np.max(np.abs(self.torques(x)) - self.max_torque[None, :]))

    def cost_of(self, ends) -> float:
        """J of eq. 16 (trapezoidal rule) for link ends (K, N, 2), m^2 / m^2 = dimensionless."""
        r = self.residuals_of(ends)
        return float(r @ r)

    def residuals(self, arm: ArmModel, x, *, data=None) -> np.ndarray:
        """Simulate under ``torques(x)`` and return the residuals of J, (K * 2N,).

        Raises ``SimulationDiverged`` if the run diverges, ``KeyboardInterrupt`` if it was interrupted.
        """
        run = self.simulate(arm, x, data=data, signals=False)  # only the link ends count
        if run.status == "interrupted":
            raise KeyboardInterrupt
        return self.residuals_of(run.ends)

    @property
    def n_residuals(self) -> int:
        return len(self.t) * self.weights.size

    def workspace(self, arm: ArmModel | None = None) -> tuple[ArmModel, object]:
        """(arm, Data): the problem's arm (built from ``urdf`` if omitted) and scratch space for its runs."""
        arm = ArmModel.from_urdf(self.urdf) if arm is None else arm
        return arm, arm.create_data()

    def evaluate(self, workspace: tuple[ArmModel, object], x) -> np.ndarray:
        """``residuals`` with a ``workspace()``."""
        arm, data = workspace
        return self.residuals(arm, x, data=data)

    def fd_steps(self) -> np.ndarray:
        """Finite-difference step per parameter, (N (n_d + 1),): a peak torque change of FD_TORQUE_STEP."""
        return np.tile(FD_TORQUE_STEP / self.peak_correction(), self.n_motors)

    def peak_correction(self) -> np.ndarray:
        """max_t |w(t) p_h(t)| per basis function, (n_d + 1,), on the samples."""
        unit = self.basis.correction(self.t, np.eye(self.basis.size))
        return np.max(np.abs(unit), axis=0)

    def fingerprint(self) -> str:
        """SHA-256 of everything that defines the problem (for checkpoints)."""
        h = hashlib.sha256()
        h.update(self.urdf.encode())
        for a in (self.t, self.tau_rigid, self.ends_desired, self.weights, self.max_torque):
            if a is not None:
                h.update(np.ascontiguousarray(a, dtype=float).tobytes())
        settings = [self.basis.name, int(self.basis.degree), float(self.basis.t_f), repr(self.stepping)]
        h.update(json.dumps(settings, sort_keys=True).encode())
        return h.hexdigest()


def check_max_torque(max_torque, n_motors: int) -> np.ndarray | None:
    """``max_torque`` as (N,) positive finite N m, or None; a ValueError naming the problem otherwise."""
    if max_torque is None:
        return None
    try:
        bound = np.asarray(max_torque, dtype=float).ravel()
    except (TypeError, ValueError) as e:
        raise ValueError(f"max_torque must be {n_motors} numbers (N m), got {max_torque!r}") from e
    if bound.shape != (n_motors,) or not np.all(np.isfinite(bound)) or np.any(bound <= 0):
        raise ValueError(f"max_torque must be {n_motors} positive finite torques (N m), got {np.atleast_1d(max_torque).tolist()}")
    return bound


class ResidualProblem(Protocol):
    """What ``Evaluator`` and ``Tracker`` need of a least-squares problem (``ShapingProblem``,
    ``identify.IdentifyProblem``): residuals r(x), their finite-difference steps, a fingerprint."""

    @property
    def n_residuals(self) -> int: ...

    def workspace(self) -> Any:
        """Process-local scratch space (a model and its Data), built once in each worker process."""
        ...

    def evaluate(self, workspace: Any, x: Any, /) -> np.ndarray:
        """r(x), (n_residuals,), with this process's workspace; raises SimulationDiverged or KeyboardInterrupt."""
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


Progress = Callable[[IterationLog], None]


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
        "converged", "max_evaluations", "stalled", "infeasible", "diverged" or
        "interrupted" (see ``optimize_shaping``).
    success : bool
        True if converged.
    message : str
        The scipy optimizer's message.
    method : str
        "least_squares" or "nelder_mead".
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


@dataclass
class Tracker:
    """Counts simulations, keeps the best point and the log, writes checkpoints."""

    problem: ResidualProblem
    method: str
    checkpoint: Path | None
    progress: Progress | None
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
        raise ValueError(f"cannot resume from checkpoint {path}: {e}") from e
    if fingerprint != tracker.fingerprint or method != tracker.method or x.shape != tracker.x_best.shape:
        raise ValueError(f"checkpoint {path} belongs to another problem or optimizer: delete it to start afresh")
    tracker.x_best, tracker.cost_best, tracker.nfev, tracker.log = x, cost, nfev, log


# ------------------------------------------------------------------ worker processes

# fork: no re-import of the caller's main module (scripts need no __main__ guard) and a fast start;
# the workers build their own Data and never touch the parent's.
_START_METHOD = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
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
                mp_context=multiprocessing.get_context(_START_METHOD),
                initializer=_init_worker,
                initargs=(problem,),
            )
        self._last: tuple[bytes, np.ndarray] | None = None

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
        if self.pool is None:
            columns = [self.problem.evaluate(self.workspace, p) for p in points]
        else:
            columns = list(self.pool.map(_worker_residuals, points))
        return np.stack([(c - r0) / h for c, h in zip(columns, self.steps, strict=True)], axis=1)


def _checked_x0(problem: ShapingProblem, x0) -> np.ndarray:
    if x0 is None:
        return np.zeros(problem.n_parameters)
    x0 = np.asarray(x0, dtype=float).ravel()
    if x0.shape != (problem.n_parameters,) or not np.all(np.isfinite(x0)):
        raise ValueError(f"x0 must hold {problem.n_parameters} finite coefficients, got shape {np.shape(x0)}")
    return x0


def optimize_shaping(
    problem: ShapingProblem,
    *,
    method: str = "gauss_newton",
    arm: ArmModel | None = None,
    linearization: Linearization | None = None,
    x0=None,
    max_evaluations: int | None = None,
    tolerance: float = 1e-3,
    workers: int = MAX_WORKERS,
    progress: Progress | None = None,
    checkpoint: str | Path | None = None,
    fixed_step_model: bool = False,
    data=None,
    start_run: RunResult | None = None,
) -> ShapingResult:
    """Minimize J (eq. 16) over the pre-shaping coefficients (eq. 17).

    Parameters
    ----------
    problem : ShapingProblem
        With ``max_torque``, only corrections within the bound count (Gauss-Newton
        keeps every step within it; the other methods do not know it: they are refused).
    method : {"gauss_newton", "least_squares", "nelder_mead"}
        Levenberg-Marquardt on Jacobians from the linearized dynamics (``Linearization``,
        Broyden-updated between refreshes); trust-region least squares with
        a parallel finite-difference Jacobian; or Nelder-Mead on J (the paper's fminsearch).
    arm : ArmModel, optional
        The problem's arm, to reuse this process's model and Data; built from
        ``problem.urdf`` if omitted.
    linearization : Linearization, optional
        Gauss-Newton's Jacobian source; the problem's arm itself by default.
    x0 : array_like, (N (n_d + 1),), optional
        Start; zero (the rigid torques alone) by default.  A checkpoint overrides it.
    max_evaluations : int, optional
        Budget of simulations of the problem's arm in this call (least squares: of
        residual evaluations, about one per iteration, not counting Jacobian
        columns); GN_EVALUATIONS (40) for Gauss-Newton, LS_EVALUATIONS (40) for
        least squares, 300 N (n_d + 1) for Nelder-Mead by default.
    tolerance : float
        Relative tolerance: Gauss-Newton and least squares stop when a step lowers
        J by less than tolerance J (least squares: scipy's ftol; its xtol is
        LS_XTOL, tiny, because a short step after a rejected one is no sign of
        convergence), Gauss-Newton also when its freshly linearized model predicts
        a decrease below tolerance^2 J; Nelder-Mead when the simplex's J spread is
        below tolerance J(x0) and its extent below tolerance |x|.
    workers : int
        Processes for the finite-difference Jacobian columns (least squares), at
        most 2; 0 or 1 computes them in this process.
    progress : callable (IterationLog) -> None, optional
        Called after every iteration.
    checkpoint : path, optional
        JSON file written after every iteration; if it exists, the run resumes
        from it (it must come from the same problem and method).
    fixed_step_model : bool
        Gauss-Newton with an adaptive-step problem: iterate on its fixed-step copy
        (``cheap_problem``, about half the wall per run) shifted onto the problem's
        own runs, which check every converged model result.  Off (the default): every
        iterate is a run of the problem.  On the paper's 2 x 99 arm the copy costs more
        than it saves: its link ends are a few mm off, more than the optimum's, and the
        shift moves with the coefficients, so the search needs three rounds of shifts,
        each breaking the Broyden-updated Jacobian (linear case: 35 runs and 7 Jacobians
        against 15 runs and 2 Jacobians of the problem, same J to 1e-4; parabola: 37 and
        7 against 19 and 2).
    data : pinocchio.Data, optional
        Gauss-Newton: scratch Data of ``arm`` for its runs (one is created if omitted).
    start_run : RunResult, optional
        Gauss-Newton: the run of ``problem.simulate(arm, x0)`` if already simulated
        (e.g. tau_0 alone for a zero x0), used instead of simulating x0 again (it is
        still counted in ``nfev``); ignored when a checkpoint moves the start.

    Returns
    -------
    ShapingResult
        Always the best point evaluated (never a later, worse one), never worse than
        x0 when x0 is within the torque bound.  ``status``: "converged";
        "max_evaluations" (budget spent); "stalled" (Gauss-Newton: no step along
        its model lowers J); "infeasible" (no correction keeps the torques within
        ``max_torque``); "diverged" (every start diverges); "interrupted" after
        Ctrl-C (the checkpoint holds the best point so far).
    """
    if method not in METHODS:
        raise ValueError(f"optimizer must be one of {METHODS}, got {method!r}")
    if isinstance(workers, bool) or not isinstance(workers, int) or not 0 <= workers <= MAX_WORKERS:
        raise ValueError(f"workers must be an integer from 0 to {MAX_WORKERS}, got {workers!r}")
    if max_evaluations is not None and (
        isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int) or max_evaluations < 1
    ):
        raise ValueError(f"max_evaluations must be a positive integer, got {max_evaluations!r}")
    if not (np.isfinite(tolerance) and tolerance > 0):
        raise ValueError(f"tolerance must be positive, got {tolerance!r}")
    if problem.max_torque is not None and method != "gauss_newton":
        raise ValueError(f"a torque bound (max_torque) needs the gauss_newton optimizer, not {method}")
    arm = ArmModel.from_urdf(problem.urdf) if arm is None else arm
    if arm.urdf != problem.urdf:
        raise ValueError("arm is not the problem's arm (their URDFs differ)")
    n = problem.n_parameters
    tracker = Tracker(problem, method, None if checkpoint is None else Path(checkpoint), progress, _checked_x0(problem, x0))
    resume(tracker)
    x_start = tracker.x_best
    tracker.start = time.perf_counter()
    scipy_result = None
    if method == "gauss_newton":
        from flexarm_pin.preshape.gauss_newton import GN_EVALUATIONS, Linearization, _gauss_newton, _Model, cheap_problem

        known = None if start_run is None else (_checked_x0(problem, x0), start_run)
        model = _Model(problem, cheap_problem(problem) if fixed_step_model else None, arm, tracker, data, known)
        try:
            budget, source = max_evaluations or GN_EVALUATIONS, linearization or Linearization.of_model(arm)
            scipy_result = _gauss_newton(problem, model, tracker, x_start, budget, tolerance, source)
        except KeyboardInterrupt:
            pass
    else:
        workers = workers if method == "least_squares" else 0
        evaluator = Evaluator(problem, workers, workspace=problem.workspace(arm))
        try:
            if method == "least_squares":
                scipy_result = trust_region(problem, evaluator, tracker, x_start, max_evaluations or LS_EVALUATIONS, tolerance)
            else:
                scipy_result = _nelder_mead(problem, evaluator, tracker, x_start, max_evaluations or 300 * n, tolerance)
        except KeyboardInterrupt:
            pass
        finally:
            evaluator.close()
    if scipy_result is None:
        status, message = "interrupted", "interrupted by the user"
    elif isinstance(scipy_result.status, str):
        status, message = scipy_result.status, str(scipy_result.message)
    elif scipy_result.success:
        status, message = "converged", str(scipy_result.message)
    else:
        status, message = "max_evaluations", str(scipy_result.message)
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
        tracker.nfev += J.shape[1]
        return J

    return least_squares(
        fun,
        x0,
        jac=jac,
        method="trf",
        x_scale="jac",
        ftol=tolerance,
        xtol=LS_XTOL,
        gtol=1e-12,
        max_nfev=max_nfev,
        bounds=(-np.inf, np.inf) if bounds is None else bounds,
        callback=callback,
    )


def _nelder_mead(problem, evaluator: Evaluator, tracker: Tracker, x0, maxfev: int, tolerance: float):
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
            "maxiter": 10 * maxfev,
            "adaptive": True,
            "xatol": tolerance * scale,
            "fatol": tolerance * cost0 if np.isfinite(cost0) else 0.0,
        },
    )
