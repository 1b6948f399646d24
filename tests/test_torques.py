"""Internal joint torques (flexarm_pin.model.torques, eqs. 9-10, 14-15) against independent forms.

Springs against the gradient of their energy, dampers against the sign of their power,
cogging and friction against the paper's equations typed out again with the paper's
numbers, the friction state against a scipy integration of its own ODE, and gravity
(along -z, normal to the arm's plane) against zero.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import friction_state_rate, joint_torque, motor_disturbance
from flexarm_pin.model.torques import (
    CoggingParams,
    Disturbances,
    FrictionParams,
    cogging_slope,
    cogging_torque,
    damper_torque,
    friction_limit,
    friction_rate,
    friction_rate_jacobian,
    spring_energy,
    spring_torque,
)

# --------------------------------------------------------------------------------------
# Springs and dampers (eqs. 9-10)
# --------------------------------------------------------------------------------------


def test_spring_torque_is_minus_the_energy_gradient():
    rng = np.random.default_rng(21)
    h = 1e-6
    for _ in range(5):
        n = 17
        kappa = rng.uniform(0.0, 200.0, n)
        kappa[rng.integers(0, n, 3)] = 0.0  # motors: no spring
        q = rng.uniform(-3.0, 3.0, n)
        grad = np.array([(spring_energy(kappa, q + h * e) - spring_energy(kappa, q - h * e)) / (2 * h) for e in np.eye(n)])
        np.testing.assert_allclose(spring_torque(kappa, q), -grad, rtol=1e-6, atol=1e-6)


def test_spring_energy_is_eq_9():
    kappa = np.array([0.0, 3.0, 5.0])
    q = np.array([0.4, -0.7, 2.0])
    assert spring_energy(kappa, q) == pytest.approx(3.0 * (1 - math.cos(-0.7)) + 5.0 * (1 - math.cos(2.0)), rel=1e-15)
    # vectorized over leading axes: a trajectory (K, nv) -> (K,)
    assert spring_energy(kappa, np.stack([q, 2 * q])).shape == (2,)


def test_damper_power_is_never_positive():
    rng = np.random.default_rng(22)
    for _ in range(200):
        n = int(rng.integers(1, 30))
        c = rng.uniform(0.0, 1.0, n) * (rng.random(n) < 0.8)
        v = rng.normal(0.0, 10.0, n) * 10.0 ** rng.integers(-3, 3)
        assert v @ damper_torque(c, v) <= 0.0
    np.testing.assert_array_equal(damper_torque(np.array([0.15, 0.0]), np.array([2.0, 5.0])), [-0.3, 0.0])


# --------------------------------------------------------------------------------------
# Cogging (eq. 15)
# --------------------------------------------------------------------------------------


def eq_15_paper(theta):
    """Eq. 15 with the paper's numbers, typed out: T_cg = 0.1 N m, n_p = 2."""
    return 0.1 * (
        -0.7937 * np.sin(2 * theta)
        - 0.3586 * np.sin(4 * theta)
        - 0.0341 * np.sin(6 * theta)
        + 0.0039 * np.sin(8 * theta)
        - 0.0016 * np.sin(10 * theta)
        - 0.0064 * np.sin(12 * theta)
    )


def test_cogging_equals_eq_15_written_out():
    theta = np.random.default_rng(23).uniform(-10.0, 10.0, 500)
    np.testing.assert_allclose(cogging_torque(CoggingParams(), theta), eq_15_paper(theta), rtol=0, atol=1e-15)


@pytest.mark.parametrize("poles", [1, 2, 3, 5])
def test_cogging_is_periodic_with_the_pole_pitch(poles):
    p = CoggingParams(poles=poles)
    assert p.period == pytest.approx(2 * math.pi / poles, rel=1e-15)
    theta = np.random.default_rng(24).uniform(-5.0, 5.0, 200)
    base = cogging_torque(p, theta)
    for k in (1, 2, -3):
        np.testing.assert_allclose(cogging_torque(p, theta + k * p.period), base, rtol=0, atol=1e-13)
    # and not with half of it: the first harmonic (B_1) dominates
    assert np.max(np.abs(cogging_torque(p, theta + p.period / 2) - base)) > 0.05


def test_cogging_slope_is_the_derivative_of_eq_15():
    theta = np.random.default_rng(28).uniform(-4.0, 4.0, 100)
    h = 1e-6
    fd = (eq_15_paper(theta + h) - eq_15_paper(theta - h)) / (2 * h)
    np.testing.assert_allclose(cogging_slope(CoggingParams(), theta), fd, rtol=0, atol=1e-8)


def test_cogging_shapes():
    p = CoggingParams()
    assert cogging_torque(p, np.zeros(3)).shape == (3,)
    assert cogging_torque(p, np.zeros((4, 2))).shape == (4, 2)


# --------------------------------------------------------------------------------------
# Friction (eq. 14)
# --------------------------------------------------------------------------------------


def eq_14_paper(w, z, k=1000.0):
    """Eq. 14 typed out with the paper's numbers (tau_S = 0.2, tau_C = 0.1 N m, nu_s = 0.1 rad/s)."""
    tau_l = 0.1 + (0.2 - 0.1) * np.exp(-((w / 0.1) ** 2))
    return k * w * (1.0 - z / tau_l * np.sign(w))


def test_friction_rate_equals_eq_14_written_out():
    rng = np.random.default_rng(25)
    w = np.concatenate([rng.normal(0.0, 0.3, 300), rng.normal(0.0, 5.0, 100), [0.0, -0.0]])
    z = rng.uniform(-0.3, 0.3, w.size)
    p = FrictionParams()
    np.testing.assert_allclose(friction_rate(p, w, z), eq_14_paper(w, z), rtol=1e-13, atol=1e-13)
    p2 = FrictionParams(stiffness=250.0)
    np.testing.assert_allclose(friction_rate(p2, w, z), eq_14_paper(w, z, k=250.0), rtol=1e-13, atol=1e-13)


def test_friction_limit_goes_from_static_to_coulomb():
    p = FrictionParams()
    assert friction_limit(p, 0.0) == pytest.approx(0.2, rel=1e-15)
    assert friction_limit(p, 0.1) == pytest.approx(0.1 + 0.1 / math.e, rel=1e-15)
    assert friction_limit(p, 10.0) == pytest.approx(0.1, rel=1e-15)
    assert friction_limit(p, -0.1) == friction_limit(p, 0.1)


@pytest.mark.parametrize("w", [0.03, 0.1, 0.5, -0.2, -3.0])
def test_friction_state_settles_on_the_limit_torque_in_steady_sliding(w):
    p = FrictionParams()
    limit = friction_limit(p, w) * math.copysign(1.0, w)
    t_relax = abs(friction_limit(p, w)) / (p.stiffness * abs(w))  # s, the ODE's time constant
    sol = solve_ivp(
        lambda t, z: friction_rate(p, np.array([w]), z),
        (0.0, 30 * t_relax),
        [0.0],
        method="LSODA",
        rtol=1e-10,
        atol=1e-13,
        dense_output=True,
    )
    assert sol.status == 0
    z = sol.sol(np.linspace(0.0, 30 * t_relax, 400))[0]
    assert np.all(np.abs(z) <= abs(limit) * (1 + 1e-8))  # bounded by the limit torque
    assert np.all(np.diff(z) * np.sign(w) >= -1e-12)  # approaches it monotonically
    assert z[-1] == pytest.approx(limit, rel=1e-9)


def test_friction_rate_jacobian_matches_finite_differences():
    rng = np.random.default_rng(29)
    w = rng.choice([-1.0, 1.0], 200) * rng.uniform(0.01, 2.0, 200)  # away from w = 0 (|w| kinks there)
    z = rng.uniform(-0.25, 0.25, 200)
    p = FrictionParams()
    g_w, g_z = friction_rate_jacobian(p, w, z)
    h = 1e-7
    fd_w = (eq_14_paper(w + h, z) - eq_14_paper(w - h, z)) / (2 * h)
    fd_z = (eq_14_paper(w, z + h) - eq_14_paper(w, z - h)) / (2 * h)
    np.testing.assert_allclose(g_w, fd_w, rtol=1e-6, atol=1e-4)
    np.testing.assert_allclose(g_z, fd_z, rtol=1e-6, atol=1e-4)


def test_friction_state_does_not_move_at_rest():
    p = FrictionParams()
    np.testing.assert_array_equal(friction_rate(p, np.zeros(3), np.array([-0.15, 0.0, 0.19])), 0.0)


# --------------------------------------------------------------------------------------
# Assembly and gravity on the generated arm
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def arm(three_link_arm) -> ArmModel:
    return ArmModel.from_params(three_link_arm)


def test_joint_torque_assembles_every_term_once(arm):
    rng = np.random.default_rng(26)
    q, v = rng.normal(0.0, 0.5, arm.nv), rng.normal(0.0, 2.0, arm.nv)
    u, z = rng.normal(size=arm.n_motors), rng.uniform(-0.2, 0.2, arm.n_motors)
    dist = Disturbances.paper()
    theta = q[arm.motor_v]
    expected = -arm.stiffness * np.sin(q) - arm.damping * v
    expected[arm.motor_v] += u + eq_15_paper(theta) - z
    np.testing.assert_allclose(joint_torque(arm, q, v, u, z, dist), expected, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(motor_disturbance(Disturbances(), theta, z), 0.0)
    np.testing.assert_allclose(friction_state_rate(arm, v, z, dist), eq_14_paper(v[arm.motor_v], z), rtol=1e-13)
    np.testing.assert_array_equal(friction_state_rate(arm, v, z, Disturbances()), 0.0)


def test_gravity_along_minus_z_gives_no_joint_torque(arm):
    assert np.allclose(arm.model.gravity.linear, [0.0, 0.0, -9.81])
    data = arm.model.createData()
    rng = np.random.default_rng(27)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, arm.nv)
        g = pin.computeGeneralizedGravity(arm.model, data, q)
        assert np.max(np.abs(g)) <= 1e-12
