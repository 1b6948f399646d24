"""Link-end sensitivities from the linearized dynamics (flexarm_pin.simulation.sensitivity) against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.preshape.gauss_newton import Linearization
from flexarm_pin.preshape.optimize import ShapingProblem
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.simulation.sensitivity import end_sensitivities
from flexarm_pin.simulation.stepping import Adaptive

PATH = linear_path(0.5, 0.5, t_f=0.8, extension=0.2)
TIGHT = Adaptive(tol=1e-8)  # adaptive steps tight enough that central differences resolve the O(h^2) of BDF2


@pytest.fixture(scope="module")
def arm() -> ArmModel:
    return ArmModel.from_params(paper_arm(segments=5))


@pytest.fixture(scope="module")
def problem(arm) -> ShapingProblem:
    return ShapingProblem.from_path(arm, PATH, make_basis("legendre", degree=2, t_f=PATH.t_f), stepping=TIGHT)


def test_end_sensitivities_match_central_differences_of_full_runs(arm, problem):
    x = np.array([2.0, -1.0, 0.5, 0.3, 0.4, -0.2])  # a run well away from the rigid torques
    traj = problem.simulate(arm, x)
    sens = end_sensitivities(arm, problem.t, traj.q, traj.v, problem.torques(x), problem.torque_jacobian())
    assert sens.shape == (len(problem.t), 2, 2, 6)
    for j, h in enumerate(np.tile(0.05 / problem.peak_correction(), 2)):  # 0.05 N m peak torque steps
        step = h * np.eye(6)[j]
        ends = [problem.simulate(arm, x + s).ends for s in (step, -step)]
        central = (ends[0] - ends[1]) / (2 * h)
        # BDF2 on the run's 1 ms samples: within 1 % of the column's peak
        np.testing.assert_allclose(sens[..., j], central, atol=0.01 * np.max(np.abs(central)))


def test_residual_jacobian_is_the_scaled_sensitivity(arm, problem):
    x = np.zeros(6)
    jac = Linearization.of_model(arm).jacobian(problem, x)
    h = 0.05 / problem.peak_correction()[0]
    step = h * np.eye(6)[0]
    central = (problem.residuals(arm, x + step) - problem.residuals(arm, x - step)) / (2 * h)
    np.testing.assert_allclose(jac[:, 0], central, atol=0.01 * np.max(np.abs(central)))


def test_coarse_arms_extrapolate_linearly_in_one_over_n():
    lin = Linearization.of_arm(paper_arm(segments=99), coarse=(20, 30))
    assert lin.segments == (20, 30) and [a.nv for a in lin.arms] == [40, 60]
    w_a, w_b = lin.coefficients
    # weights of the line through (1/20, J_a) and (1/30, J_b), evaluated at 1/99
    assert w_a + w_b == pytest.approx(1.0)
    assert w_a / 20 + w_b / 30 == pytest.approx(1 / 99)
    small = paper_arm(segments=10)
    assert Linearization.of_arm(small).arms[0].nv == 20  # no coarser arm: the arm itself


def test_bad_samples_are_value_errors(arm, problem):
    traj = problem.simulate(arm, np.zeros(6))
    u, du = problem.torques(np.zeros(6)), problem.torque_jacobian()
    with pytest.raises(ValueError, match="uniform"):
        end_sensitivities(arm, problem.t**2, traj.q, traj.v, u, du)
    with pytest.raises(ValueError, match="samples"):
        end_sensitivities(arm, problem.t, traj.q[:-1], traj.v, u, du)
