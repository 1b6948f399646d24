"""Gauss-Newton pre-shaping: Levenberg-Marquardt on Jacobians from the linearized dynamics.

The ``"gauss_newton"`` method of ``optimize.optimize_shaping`` (the default): Jacobians of the
link-end errors from the linearization (``sensitivity``, Pinocchio's ABA derivatives) of the
arm or of coarser copies of it (``Linearization``: 2 x 20 and 2 x 30 rods, extrapolated in
1/n) along the current run, Broyden-updated between refreshes.  Its iterates are runs of the
problem, or, optionally, of a fixed-step copy of it (``cheap_problem``) shifted onto the
problem's own runs (``SearchModel``).  Optional torque bounds (``max_torque``) are linear in
the coefficients; each step solves its bounded least-squares subproblem as a least-distance
program (NNLS).  docs/commands/paper.md gives what this costs and how well the Jacobians agree
with finite differences on the paper's arm.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import interp1d
from scipy.linalg import cho_solve, cholesky, solve_triangular
from scipy.optimize import OptimizeResult, nnls

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.errors import SimulationDiverged
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.preshape.common import SolverSettings, Tracker
from flexarm_pin.preshape.problem import TORQUE_SLACK, ShapingProblem
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.sensitivity import end_sensitivities
from flexarm_pin.simulation.stepping import Fixed

COARSE_SEGMENTS = (20, 30)  # rods per link of the arms whose linearizations give the Jacobian
LINEARIZATION_DT = 2e-3  # s, time step of the runs linearized for a Jacobian (and of their linearization)
GN_EVALUATIONS = 40  # default budget of simulations (of the problem and of its fixed-step copy)
GN_LAMBDA0 = 1e-4  # initial Levenberg-Marquardt damping, relative to the scaled J^T J
GN_MAX_LAMBDA = 1e8  # damping beyond which no step can lower J: "stalled"
GN_XTOL = 1e-10  # relative (scaled) step at which the iterate is resolved to round-off
MAPPING_ROUNDS = 3  # shifts of the cheap model onto the problem's runs
CHEAP_DT = 2e-3  # s, fixed BDF2 steps (and samples) of the model Gauss-Newton iterates on: 2.4 mm off, half the wall
GN_ACCEPT = 1e-4  # accept a step whose actual decrease is at least this fraction of the predicted one
GN_UNDAMPED = 1e-8  # damping of the "undamped" step that tests for stationarity, relative to GN_LAMBDA0
SCALE_FLOOR = 1e-300  # smallest column scale of the damping: a column of zeros (no effect on r) stays finite
CONSTRAINT_RTOL = 1e-12  # relative violation of G x <= g taken as round-off
NNLS_ITERATIONS_PER_COLUMN = 50  # iteration budget of the least-distance program's NNLS, per unknown
LDP_ZERO_RESIDUAL = 1e-10  # an NNLS residual this small: the least-distance program is infeasible


@dataclass(frozen=True, eq=False)
class Linearization:
    """Source of the Gauss-Newton Jacobians: the linearized dynamics of one or two discretizations of the arm.

    With two arms of n_a < n_b rods per link, the Jacobian is extrapolated to the
    problem's n rods linearly in 1/n (the model converges at first order in 1/n,
    docs/model.md): J = J_b + f (J_b - J_a), f = (1/n - 1/n_b) / (1/n_b - 1/n_a).
    One arm gives its Jacobian as it is (exact when it is the problem's arm).
    """

    arms: tuple[ArmModel, ...]
    segments: tuple[int, ...]  # rods per link of each arm (of its longest link)
    target_segments: int  # of the problem's arm

    @classmethod
    def of_arm(cls, params: ArmParams, *, model: ArmModel | None = None, coarse=COARSE_SEGMENTS) -> Linearization:
        """The problem arm ``params`` itself if it has no more rods per link than ``coarse`` does, else the coarse arms.

        A coarse arm has ``c`` rods on its longest link and proportionally fewer on the others.
        """
        from flexarm_pin.config.files import with_segments

        n = max(link.segments for link in params.links)
        levels = sorted({int(c) for c in coarse if 0 < c < n})
        if not levels or len(levels) != len(tuple(coarse)):
            return cls((model or ArmModel.from_params(params),), (n,), n)
        arms = tuple(
            ArmModel.from_params(with_segments(params, segments=[max(1, round(link.segments * c / n)) for link in params.links]))
            for c in levels
        )
        return cls(arms, tuple(levels), n)

    @classmethod
    def of_model(cls, arm: ArmModel) -> Linearization:
        """The arm's own linearization (exact Jacobians up to the O(h^2) of ``sensitivity``)."""
        return cls((arm,), (0,), 0)

    @property
    def coefficients(self) -> tuple[float, ...]:
        """Weights of the arms' Jacobians (sum 1)."""
        if len(self.arms) == 1:
            return (1.0,)
        (n_a, n_b), n = self.segments, self.target_segments
        f = (1.0 / n - 1.0 / n_b) / (1.0 / n_b - 1.0 / n_a)
        return (-f, 1.0 + f)

    def jacobian(self, problem: ShapingProblem, x) -> np.ndarray:
        """dr/dx (K * 2N, P) at x: each arm run under torques(x) and linearized along the run.

        The runs take fixed BDF2 steps of about LINEARIZATION_DT (of the sampling if
        the samples do not fit that grid) and are linearized on that grid; the
        sensitivities are interpolated linearly onto the problem's samples.
        """
        h = float(problem.t[1] - problem.t[0])
        stride = max(1, round(LINEARIZATION_DT / h))
        if (len(problem.t) - 1) % stride:
            stride = 1  # the coarser grid must end on the last sample
        grid = np.arange(0, len(problem.t), stride)
        t, du_dx, u = problem.t[grid], problem.torque_jacobian()[grid], problem.torques(x)
        table = TorqueTable(problem.t, u)
        steps = problem.stepping if isinstance(problem.stepping, Fixed) else Fixed(stride * h, order=2)  # a fixed-step
        # problem: linearize its own discrete runs
        total: np.ndarray | float = 0.0
        for arm, weight in zip(self.arms, self.coefficients, strict=True):
            try:
                traj = simulate(arm, table, duration=problem.t[-1], output_dt=stride * h, stepping=steps, signals=False)
            except SimulationDiverged:  # too violent a run for these fixed steps: the problem's own stepping and sampling
                traj = simulate(arm, table, duration=problem.t[-1], output_dt=h, stepping=problem.stepping, signals=False)
            states = traj.joint_states("the sensitivities")
            q, v = (np.array([np.interp(t, traj.t, y[:, j]) for j in range(arm.nv)]).T for y in states)
            sens = end_sensitivities(arm, t, q, v, u[grid], du_dx)
            total = total + weight * sens
        if stride > 1:
            total = interp1d(t, total, axis=0, assume_sorted=True)(problem.t)
        return problem.jacobian_of(total)


def _ldp(e: np.ndarray, f: np.ndarray) -> np.ndarray | None:
    """min |z| subject to e z >= f (least distance programming by NNLS, Lawson and Hanson ch. 23); None if infeasible."""
    n = e.shape[1]
    scale = max(float(np.max(np.abs(f))), 1.0)
    a = np.vstack([e.T, f[None, :] / scale])
    target = np.zeros(n + 1)
    target[-1] = 1.0
    u, _ = nnls(a, target, maxiter=NNLS_ITERATIONS_PER_COLUMN * a.shape[1])
    res = a @ u - target
    if np.linalg.norm(res) < LDP_ZERO_RESIDUAL or res[-1] > -CONSTRAINT_RTOL:
        return None
    return -res[:n] / res[-1] * scale


def cheap_problem(problem: ShapingProblem) -> ShapingProblem | None:
    """The problem on every CHEAP_DT-th sample with fixed BDF2 steps of CHEAP_DT, or None.

    None when the problem already takes fixed steps, or its samples do not fit the coarser grid.
    """
    h = float(problem.t[1] - problem.t[0])
    stride = round(CHEAP_DT / h)
    fixed = isinstance(problem.stepping, Fixed)
    if fixed or stride < 2 or (len(problem.t) - 1) % stride or not np.isclose(stride * h, CHEAP_DT):
        return None
    pick = slice(None, None, stride)
    return dataclasses.replace(
        problem, t=problem.t[pick], tau_rigid=problem.tau_rigid[pick], ends_desired=problem.ends_desired[pick],
        output_dt=stride * h, stepping=Fixed(stride * h, order=2),
    )  # fmt: skip


def _lm_step(gram, grad, lam, scale, x, constraints) -> np.ndarray | None:
    """argmin |r + J d|^2 + lam |diag(scale) d|^2 from gram = J^T J, grad = J^T r; within G (x + d) <= g if given.

    Through the Cholesky factor R of J^T J + lam diag(scale)^2: the constrained step is
    d = d_free + R^-1 z with z the least-distance solution of G R^-1 z <= g - G (x + d_free).
    Returns None if no step satisfies the constraints.
    """
    rm = cholesky(gram + lam * np.diag(scale**2), lower=False)
    d_free = cho_solve((rm, False), -grad)
    if constraints is None:
        return d_free
    g_mat, g = constraints
    slack = g - g_mat @ (x + d_free)
    if np.all(slack >= -CONSTRAINT_RTOL * (1.0 + np.abs(g))):
        return d_free
    g_r = solve_triangular(rm, g_mat.T, trans="T", lower=False).T  # G R^-1
    z = _ldp(-g_r, -slack)
    return None if z is None else d_free + solve_triangular(rm, z, lower=False)


class SearchModel:
    """The residuals Gauss-Newton iterates on: a cheaper fixed-step problem, shifted onto the problem's own runs.

    r_model(x) = r_cheap(x) evaluated on link ends moved by an offset, the difference
    between the problem's run and the cheap run at the last corrected point (output
    space mapping: the optimum of the shifted model is the problem's to first order
    in the offset's change).  Without a cheap problem the model is the problem itself.
    """

    def __init__(
        self, problem: ShapingProblem, cheap: ShapingProblem | None, arm: ArmModel, tracker: Tracker, data=None, known=None
    ):
        self.problem, self.cheap, self.arm, self.tracker = problem, cheap, arm, tracker
        self.data = arm.create_data() if data is None else data  # large: DATA_BYTES_PER_NV3 nv^3 bytes
        self.stride = 1 if cheap is None else round(cheap.output_dt / problem.output_dt)
        self.offset = 0.0
        self._last: tuple[bytes, np.ndarray | None] | None = None
        self._known = known  # (x, the problem's run at x) simulated before the search, or None

    @property
    def target(self) -> ShapingProblem:
        """The problem whose runs the iterates are: the cheap copy if any, else the problem."""
        return self.problem if self.cheap is None else self.cheap

    def drop_cheap_copy(self) -> None:
        """Iterate on the problem itself from now on (the fixed-step copy diverges where the problem does not)."""
        self.cheap, self.stride, self._last = None, 1, None

    def residuals(self, x) -> np.ndarray | None:
        """Model residuals at x (None if its run diverges); one simulation, counted."""
        key = np.asarray(x, dtype=float).tobytes()
        if self._last is not None and self._last[0] == key:
            return self._last[1]
        if self.cheap is None:
            r = self.accurate(x)[0]
        else:
            self.tracker.nfev += 1
            run = self._run(self.cheap, x)
            r = None if run is None else self.cheap.residuals_of(run.ends + self.offset)
        self._last = (key, r)
        return r

    def accurate(self, x) -> tuple[np.ndarray | None, float]:
        """The problem's residuals and J at x (one run), recorded by the tracker (inf beyond the torque bound).

        The run known before the search is used, not repeated, if x is its point (counted all the same).
        """
        key = np.asarray(x, dtype=float).tobytes()
        if self._known is not None and self._known[0].tobytes() == key:
            run, self._known = self._known[1], None
        else:
            run = self._run(self.problem, x)
        ends = None if run is None else run.ends
        r = None if ends is None else self.problem.residuals_of(ends)
        cost = float(r @ r) if r is not None and np.all(np.isfinite(r)) else np.inf
        self.tracker.evaluated(x, cost if self.problem.torque_excess(x) <= TORQUE_SLACK else np.inf, run)
        if self.cheap is None:
            self._last = (key, r)  # the model's residuals at x too: not run again
        elif ends is not None:
            self.tracker.nfev += 1
            cheap = self._run(self.cheap, x)
            if cheap is not None:
                self.offset = ends[:: self.stride] - cheap.ends
                self._last = None
        return r, cost

    def _run(self, problem: ShapingProblem, x) -> RunResult | None:
        try:
            run = problem.simulate(self.arm, x, data=self.data, signals=False)  # only the link ends count
        except SimulationDiverged:
            return None
        return run


def solve_gauss_newton(problem: ShapingProblem, tracker: Tracker, x_start, settings: SolverSettings) -> OptimizeResult:
    """The ``"gauss_newton"`` solver of the registry: ``gauss_newton`` with the settings' model, budget and Jacobians.

    Budget: GN_EVALUATIONS simulations (of the problem and of its fixed-step copy) by default.
    Stops when a step lowers J by less than ``tolerance`` J, or when its freshly linearized model
    predicts a decrease below tolerance^2 J.  ``settings.start_run`` (the run at x0) is used
    instead of simulating x0 again, unless a checkpoint moved the start.
    """
    known = None if settings.start_run is None else (settings.x0, settings.start_run)
    cheap = cheap_problem(problem) if settings.fixed_step_model else None
    model = SearchModel(problem, cheap, settings.arm, tracker, settings.data, known)
    budget = settings.max_evaluations or GN_EVALUATIONS
    source = settings.linearization or Linearization.of_model(settings.arm)
    return gauss_newton(problem, model, tracker, x_start, budget, settings.tolerance, source)


def gauss_newton(
    problem: ShapingProblem,
    model: SearchModel,
    tracker: Tracker,
    x0,
    max_nfev: int,
    tolerance: float,
    linearization: Linearization,
) -> OptimizeResult:
    """Levenberg-Marquardt on linearized Jacobians (refreshed, Broyden-updated in between) and model residuals.

    The iterations run on ``model`` (a cheap fixed-step problem shifted onto the
    problem's runs); when they converge, the problem's own run at the result
    updates the shift and, if it lowered J by more than the tolerance, the
    iterations resume (at most MAPPING_ROUNDS times).  When no step lowers J along
    the coarse arms' Jacobian, the search goes on with the problem arm's own
    linearization (exact, and costly on a fine arm).  A start beyond the torque
    bound is first moved to the nearest point within it.
    """
    start = _feasible_start(problem, model, tracker, x0)
    if isinstance(start, OptimizeResult):
        return start
    r = model.residuals(start)
    if r is None:  # the fixed-step copy diverges where the problem's run does not: iterate on the problem itself
        model.drop_cheap_copy()
        r = model.residuals(start)
    assert r is not None  # x's own run did not diverge
    search = _Search(problem, model, tracker, start, r, tolerance, linearization)
    rounds = 0
    while tracker.nfev < max_nfev:
        outcome = search.iterate()
        if outcome is None:
            continue
        if isinstance(outcome, OptimizeResult):
            return outcome
        if model.cheap is None:
            return OptimizeResult(success=True, status="converged", message=outcome)
        best_before = tracker.cost_best
        model.accurate(search.x)  # the problem's own run: new shift
        tracker.iteration()
        rounds += 1
        if best_before - tracker.cost_best <= tolerance * best_before or rounds >= MAPPING_ROUNDS:
            return OptimizeResult(success=True, status="converged", message=f"{outcome}; the problem's own run confirms it")
        r_shifted = model.residuals(search.x)
        if r_shifted is None:
            return OptimizeResult(success=False, status="stalled", message="the fixed-step copy diverges at the best point")
        search.r, search.cost = r_shifted, float(r_shifted @ r_shifted)
    return OptimizeResult(success=False, status="max_evaluations", message=f"budget of {max_nfev} simulations spent")


def _feasible_start(problem: ShapingProblem, model: SearchModel, tracker: Tracker, x0) -> np.ndarray | OptimizeResult:
    """x0 (its run recorded as the first iteration), moved to the nearest point within the torque bound if beyond it;
    or the result "infeasible" (no point within it) or "diverged" (the start's run diverges)."""
    x = np.array(x0, dtype=float)
    _, cost = model.accurate(x)
    tracker.iteration()
    if problem.torque_excess(x) > TORQUE_SLACK:
        n = len(x)
        nearest = _lm_step(np.zeros((n, n)), np.zeros(n), 1.0, np.ones(n), x, problem.torque_constraints())
        if nearest is None:
            return OptimizeResult(success=False, status="infeasible", message="no correction keeps the torques within max_torque")
        x = x + nearest
        _, cost = model.accurate(x)
    if not np.isfinite(cost):
        return OptimizeResult(success=False, status="diverged", message="the start diverges")
    return x


class _Search:
    """The state of one Levenberg-Marquardt search: iterate, model residuals and J, Jacobian, damping.

    ``iterate`` takes one step (or refreshes the Jacobian) and says whether the search is done.
    """

    def __init__(self, problem, model: SearchModel, tracker: Tracker, x, r, tolerance: float, linearization: Linearization):
        self.model, self.tracker, self.tolerance, self.linearization = model, tracker, tolerance, linearization
        self.constraints = problem.torque_constraints()
        self.x, self.r, self.cost = x, r, float(r @ r)
        self.refresh()
        self.scale = np.maximum(np.linalg.norm(self.jac, axis=0), SCALE_FLOOR)
        self.lam, self.nu = GN_LAMBDA0, 2.0

    def refresh(self) -> None:
        """The Jacobian linearized afresh at x."""
        self.jac, self.fresh = self.linearization.jacobian(self.model.target, self.x), True
        self.tracker.jacobians += 1

    def iterate(self) -> str | OptimizeResult | None:
        """One step; None to go on, the reason the model search converged, or the result "stalled"."""
        gram, grad = self.jac.T @ self.jac, self.jac.T @ self.r
        d = _lm_step(gram, grad, self.lam, self.scale, self.x, self.constraints)
        predicted = -float(2.0 * grad @ d + d @ gram @ d)
        small = self.tolerance * self.tolerance * self.cost
        if predicted <= small:
            d_gn = _lm_step(gram, grad, GN_LAMBDA0 * GN_UNDAMPED, self.scale, self.x, self.constraints)  # is x stationary?
            if -float(2.0 * grad @ d_gn + d_gn @ gram @ d_gn) <= small:
                if not self.fresh:
                    self.refresh()
                    return None
                return "the linear model predicts no further decrease"
        x_new = self.x + d
        r_new = self.model.residuals(x_new)
        cost_new = float(r_new @ r_new) if r_new is not None and np.all(np.isfinite(r_new)) else np.inf
        if np.isfinite(cost_new):
            assert r_new is not None and d is not None  # a finite cost has residuals, from a step
            self.jac = self.jac + np.outer(r_new - self.r - self.jac @ d, d) / float(d @ d)  # Broyden's secant update
            self.fresh = False
        rho = (self.cost - cost_new) / predicted
        if rho > GN_ACCEPT:
            return self._accept(x_new, r_new, cost_new, d, rho)
        return self._reject()

    def _accept(self, x_new, r_new, cost_new: float, d, rho: float) -> str | None:
        decrease = self.cost - cost_new
        self.x, self.r, self.cost = x_new, r_new, cost_new
        self.lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)  # Nielsen's damping update
        self.nu = 2.0
        self.tracker.iteration(None if self.model.cheap is None else cost_new)
        if decrease < self.tolerance * (cost_new + decrease):
            return f"a step lowered J by less than {self.tolerance:g} of J"
        if np.linalg.norm(self.scale * d) <= GN_XTOL * (np.linalg.norm(self.scale * x_new) + GN_XTOL):
            return "the step is below round-off of x"
        return None

    def _reject(self) -> OptimizeResult | None:
        self.lam *= self.nu
        self.nu *= 2.0
        if self.lam > GN_MAX_LAMBDA:
            if self.linearization.arms == (self.model.arm,):
                return OptimizeResult(success=False, status="stalled", message="no step along the linear model lowers J")
            self.linearization = Linearization.of_model(self.model.arm)  # the coarse arms mislead here: the arm's own
            self.refresh()
            self.lam, self.nu = GN_LAMBDA0, 2.0
        if not self.fresh:  # a rejected step: the Jacobian may have drifted
            self.refresh()
        return None
