"""Optimal pre-shaping (flexarm_pin.preshape.optimize, paper eqs. 16-17) on a small arm and a short task."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
from scipy.integrate import trapezoid

from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.errors import SimulationInterrupted
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.preshape.optimize import IterationLog, ShapingProblem, ShapingResult, optimize_shaping
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.simulation.stepping import Fixed

PATH = linear_path(0.5, 0.5, t_f=0.6, extension=0.2)
FAST = Fixed(4e-3, order=2)  # fixed steps: 10x faster than adaptive on this small arm


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return ArmModel.from_params(paper_arm(segments=6))


@pytest.fixture(scope="module")
def problem(arm) -> ShapingProblem:
    return ShapingProblem.from_path(arm, PATH, make_basis("legendre", degree=2, t_f=PATH.t_f), output_dt=4e-3, stepping=FAST)


def test_cost_is_eq_16_by_the_trapezoidal_rule(problem):
    rng = np.random.default_rng(2)
    ends = problem.ends_desired + rng.normal(scale=0.01, size=problem.ends_desired.shape)
    e = ends - problem.ends_desired
    # e^T R e with R = diag(10, 10, 100, 100) over (elbow x, elbow y, tip x, tip y), by hand
    integrand = 10 * e[:, 0, 0] ** 2 + 10 * e[:, 0, 1] ** 2 + 100 * e[:, 1, 0] ** 2 + 100 * e[:, 1, 1] ** 2
    assert problem.cost_of(ends) == pytest.approx(0.5 * trapezoid(integrand, problem.t), rel=1e-12)
    assert problem.cost_of(problem.ends_desired) == 0.0


def test_problem_grid_torques_and_rigid_start(arm, problem):
    assert problem.t[0] == 0.0 and problem.t[-1] == pytest.approx(PATH.duration)
    x = np.arange(6.0)
    correction = problem.torques(x) - problem.tau_rigid
    np.testing.assert_allclose(correction, problem.basis.correction(problem.t, x.reshape(2, 3)), atol=1e-12)
    # the rigid torques alone miss the path: the flexible arm lags
    assert problem.cost_of(problem.simulate(arm, np.zeros(6)).ends) > 1e-3


def test_parallel_fd_jacobian_matches_a_direct_difference(arm, problem):
    from flexarm_pin.preshape.optimize import Evaluator

    x = np.array([0.5, -0.2, 0.1, 0.05, 0.3, -0.1])
    serial = Evaluator(problem, 0, workspace=problem.workspace(arm))
    parallel = Evaluator(problem, 2, workspace=problem.workspace(arm))
    try:
        jac = serial.jacobian(x)
        np.testing.assert_array_equal(parallel.jacobian(x), jac)  # same simulations, same numbers
    finally:
        parallel.close()

    # A central difference with a 100x larger step, column by column: O(h^2) accurate, while
    # the forward difference's O(h) error is ~1e-5 of the column on this fast, nonlinear task.
    def r(y):
        return problem.residuals(arm, y)

    for j, h in enumerate(1e2 * problem.fd_steps()):
        step = h * np.eye(6)[j]
        central = (r(x + step) - r(x - step)) / (2 * h)
        np.testing.assert_allclose(jac[:, j], central, atol=5e-5 * np.max(np.abs(central)))


def test_least_squares_recovers_known_coefficients(arm, problem):
    """x_d made from the run with known coefficients: the optimum is that point, J = 0."""
    x_true = np.array([1.5, -0.8, 0.4, -0.3, 0.6, 0.2])
    reachable = dataclasses.replace(problem, ends_desired=problem.simulate(arm, x_true).ends)
    res = optimize_shaping(reachable, arm=arm, method="least_squares", workers=0, tolerance=1e-10)
    assert isinstance(res, ShapingResult) and res.status == "converged" and res.success
    np.testing.assert_allclose(res.x, x_true, rtol=1e-5, atol=1e-6)
    assert res.cost < 1e-12
    np.testing.assert_array_equal(res.coefficients, res.x.reshape(2, 3))


@pytest.fixture(scope="module")
def least_squares_run(arm, problem) -> tuple[ShapingResult, list]:
    seen = []
    return optimize_shaping(problem, arm=arm, method="least_squares", workers=0, progress=seen.append), seen


def test_least_squares_beats_nelder_mead_with_fewer_simulations(arm, problem, least_squares_run):
    ls, seen = least_squares_run
    nm = optimize_shaping(problem, arm=arm, method="nelder_mead", max_evaluations=2 * ls.nfev)
    assert ls.cost < nm.cost and ls.nfev < nm.nfev
    assert nm.status == "max_evaluations" and nm.method == "nelder_mead"
    assert [e.iteration for e in seen] == list(range(1, ls.nit + 1)) and all(isinstance(e, IterationLog) for e in seen)
    costs = [e.cost for e in ls.log]
    assert costs == sorted(costs, reverse=True) and costs[-1] == ls.cost
    assert ls.cost == pytest.approx(problem.cost_of(problem.simulate(arm, ls.x).ends), rel=1e-12)


def test_checkpoint_resumes_an_interrupted_run(arm, problem, least_squares_run, tmp_path):
    ckpt = tmp_path / "ckpt.json"

    def interrupt_after_two(entry):
        if entry.iteration == 2:
            raise KeyboardInterrupt

    with pytest.raises(SimulationInterrupted) as interrupted:  # a KeyboardInterrupt, carrying the result so far
        optimize_shaping(problem, arm=arm, method="least_squares", workers=0, checkpoint=ckpt, progress=interrupt_after_two)
    first = interrupted.value.result
    assert isinstance(interrupted.value, KeyboardInterrupt) and first.status == "interrupted" and first.nit == 2
    state = json.loads(ckpt.read_text())
    assert state["cost"] == first.cost and len(state["log"]) == 2
    second = optimize_shaping(problem, arm=arm, method="least_squares", workers=0, checkpoint=ckpt)
    assert second.status == "converged"
    assert [e.iteration for e in second.log[:2]] == [1, 2] and second.log[:2] == first.log
    assert second.cost <= first.cost and second.nfev > first.nfev
    assert second.cost == pytest.approx(least_squares_run[0].cost, rel=1e-3)
    with pytest.raises(ValueError, match="another problem or optimizer"):
        optimize_shaping(problem, arm=arm, method="nelder_mead", checkpoint=ckpt, max_evaluations=5)


@pytest.mark.parametrize("method", ["gauss_newton", "least_squares"])
def test_a_simulation_interrupted_by_ctrl_c_stops_the_search_with_what_it_had(arm, problem, method, monkeypatch):
    """Ctrl-C inside the third run: no truncated run enters the search; the result so far rides on the exception."""
    import flexarm_pin.preshape.problem as problem_module

    real, calls = problem_module.simulate, []

    def interrupted_third_run(*args, **kw):
        calls.append(1)
        if len(calls) == 3:
            run = real(*args, **kw)
            raise SimulationInterrupted(0.1, result=run.replace(status="interrupted"))
        return real(*args, **kw)

    monkeypatch.setattr(problem_module, "simulate", interrupted_third_run)
    with pytest.raises(SimulationInterrupted) as interrupted:
        optimize_shaping(problem, arm=arm, method=method, workers=0)
    so_far = interrupted.value.result
    assert so_far.status == "interrupted" and so_far.nfev < len(calls) == 3  # the interrupted run is not counted
    assert so_far.cost == pytest.approx(problem.cost_of(problem.simulate(arm, so_far.x).ends), rel=1e-12)


def test_user_errors_are_value_errors(arm, problem):
    with pytest.raises(ValueError, match="optimizer must be one of"):
        optimize_shaping(problem, arm=arm, method="bfgs")
    with pytest.raises(ValueError, match="workers must be an integer from 0 to 2"):
        optimize_shaping(problem, arm=arm, workers=3)
    with pytest.raises(ValueError, match="x0 must hold 6"):
        optimize_shaping(problem, arm=arm, x0=np.zeros(5))
    with pytest.raises(ValueError, match="differs from the path's t_f"):
        ShapingProblem.from_path(arm, PATH, make_basis("monomial", degree=2, t_f=1.0))
    with pytest.raises(ValueError, match="weights must be 4"):
        ShapingProblem.from_path(arm, PATH, problem.basis, weights=(1.0, 1.0))


# --- Gauss-Newton on linearized Jacobians ----------------------------------------------------


def test_gauss_newton_recovers_known_coefficients_with_its_own_jacobians(arm, problem):
    x_true = np.array([1.5, -0.8, 0.4, -0.3, 0.6, 0.2])
    reachable = dataclasses.replace(problem, ends_desired=problem.simulate(arm, x_true).ends)
    res = optimize_shaping(reachable, arm=arm, tolerance=1e-10)
    assert res.method == "gauss_newton" and res.status == "converged" and res.success
    np.testing.assert_allclose(res.x, x_true, rtol=1e-5, atol=1e-6)
    assert res.cost < 1e-12 and res.jacobians >= 1


def test_on_a_hard_case_the_result_is_never_worse_than_its_start_and_says_if_it_converged(arm, monkeypatch):
    """The line in t_f = 0.4 s (the rigid torques alone leave J = 13.7) from zero and from a random start."""
    import flexarm_pin.preshape.optimize as optimize

    path = linear_path(0.5, 0.5, t_f=0.4, extension=0.4)
    hard = ShapingProblem.from_path(arm, path, make_basis("legendre", degree=4, t_f=0.4), output_dt=4e-3)
    seen = []
    evaluated = optimize.Tracker.evaluated

    def spy(self, x, cost, *rest):
        seen.append(cost)
        evaluated(self, x, cost, *rest)

    monkeypatch.setattr(optimize.Tracker, "evaluated", spy)

    def run(x0, budget):
        seen.clear()
        res = optimize_shaping(hard, arm=arm, x0=x0, max_evaluations=budget)
        assert res.cost == min(seen) <= seen[0] == res.cost_start  # the best point evaluated, never a later one
        assert res.success == (res.status == "converged")
        np.testing.assert_array_equal(res.x, res.coefficients.ravel())
        return res

    bad_start = np.random.default_rng(3).normal(scale=3.0, size=hard.n_parameters)
    short = run(bad_start, 4)
    assert short.status == "max_evaluations" and max(seen[1:]) > short.cost  # later points were worse
    stuck = run(bad_start, 200)
    assert stuck.status in ("stalled", "converged") and stuck.cost <= stuck.cost_start
    from_zero = run(None, 200)
    assert from_zero.status == "converged" and from_zero.cost < 0.8 * from_zero.cost_start


def test_torque_bound_holds_at_every_sample_and_costs_accuracy(arm, problem):
    free = optimize_shaping(problem, arm=arm)
    peak = np.max(np.abs(problem.torques(free.x)), axis=0)
    bound = 0.9 * peak
    bounded_problem = dataclasses.replace(problem, max_torque=bound)
    bounded = optimize_shaping(bounded_problem, arm=arm)
    assert np.all(np.abs(bounded_problem.torques(bounded.x)) <= bound + 1e-9)
    assert free.cost < bounded.cost <= bounded.cost_start or bounded.cost_start == np.inf
    outside = optimize_shaping(bounded_problem, arm=arm, x0=1.5 * free.x)  # a start beyond the bound is moved within it
    assert np.all(np.abs(bounded_problem.torques(outside.x)) <= bound + 1e-9) and outside.cost < np.inf
    assert outside.cost_start == np.inf  # a start beyond the bound does not count as a result
    infeasible = optimize_shaping(dataclasses.replace(problem, max_torque=np.array([1e-3, 1e-3])), arm=arm)
    assert infeasible.status == "infeasible" and not infeasible.success
    with pytest.raises(ValueError, match="needs the gauss_newton optimizer"):
        optimize_shaping(bounded_problem, arm=arm, method="least_squares")
    with pytest.raises(ValueError, match="max_torque must be 2 positive"):
        ShapingProblem.from_path(arm, PATH, problem.basis, max_torque=(1.0, -1.0))


def test_constrained_step_matches_scipy_slsqp():
    """The least-distance step (NNLS) against SLSQP on the same small quadratic program."""
    from scipy.optimize import minimize

    from flexarm_pin.preshape.gauss_newton import _lm_step

    rng = np.random.default_rng(5)
    jac, r = rng.normal(size=(30, 4)), rng.normal(size=30)
    g_mat, g = rng.normal(size=(12, 4)), rng.uniform(0.05, 0.3, size=12)
    x = np.zeros(4)
    scale = np.linalg.norm(jac, axis=0)
    d = _lm_step(jac.T @ jac, jac.T @ r, 1e-3, scale, x, (g_mat, g))

    def f(y):
        return np.sum((r + jac @ y) ** 2) + 1e-3 * np.sum((scale * y) ** 2)

    bounds = {"type": "ineq", "fun": lambda y: g - g_mat @ y}
    ref = minimize(f, np.zeros(4), method="SLSQP", constraints=bounds, options={"ftol": 1e-14})
    assert np.all(g_mat @ d <= g + 1e-10) and np.any(np.isclose(g_mat @ d, g, atol=1e-8))  # a bound is active
    np.testing.assert_allclose(d, ref.x, atol=1e-6)
    contradictory = (np.vstack([g_mat[:1], -g_mat[:1]]), np.array([-1.0, -1.0]))  # g.x <= -1 and -g.x <= -1
    assert _lm_step(jac.T @ jac, jac.T @ r, 1e-3, scale, x, contradictory) is None


def test_the_start_is_simulated_once_or_not_at_all_when_its_run_is_given(arm, problem, monkeypatch):
    """Gauss-Newton reuses the start's run for its model residuals, and a run handed over as ``start_run``."""
    start_run = problem.simulate(arm, np.zeros(problem.n_parameters))
    simulated = []
    simulate = ShapingProblem.simulate

    def spy(self, arm, x, **kw):
        simulated.append(np.array(x))
        return simulate(self, arm, x, **kw)

    monkeypatch.setattr(ShapingProblem, "simulate", spy)
    plain = optimize_shaping(problem, arm=arm)
    starts = sum(not np.any(x) for x in simulated)
    runs, simulated[:] = len(simulated), []
    given = optimize_shaping(problem, arm=arm, start_run=start_run)
    assert starts == 1 and not any(not np.any(x) for x in simulated) and len(simulated) == runs - 1
    np.testing.assert_array_equal(given.x, plain.x)
    assert given.cost == plain.cost and given.cost_start == plain.cost_start and given.nfev == plain.nfev
