"""Static equilibria (flexarm_pin.model.statics): the tip load against Pinocchio's Jacobians and
finite differences, the solver against closed-form chain equilibria, and large deflections
of one paper link against the exact elastica (both discretizations, n = 5 .. 200)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import LinkParams
from flexarm_pin.model.statics import potential_energy, static_equilibrium, tip_load_torque
from flexarm_pin.validation import elastica_comparison, single_link
from flexarm_pin.validation.beam_theory import elastica_tip_force

L, EI = LinkParams().length, LinkParams().EI
FORCE = np.array([3.1, -7.4])  # N
MOMENT = 0.83  # N m


@pytest.fixture(params=["three_link_arm", "mixed_arm"])
def arm(request) -> ArmModel:
    return ArmModel.from_params(request.getfixturevalue(request.param))


def random_q(arm: ArmModel, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.4, 0.4, arm.nv)


def test_tip_load_torque_is_the_pinocchio_jacobian_transpose(arm):
    q = random_q(arm, 1)
    data = arm.model.createData()
    J = pin.computeFrameJacobian(arm.model, data, q, arm.end_frames[-1], pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    wrench = np.array([FORCE[0], FORCE[1], 0.0, 0.0, 0.0, MOMENT])
    tau, _ = tip_load_torque(arm, q, force=FORCE, moment=MOMENT)
    np.testing.assert_allclose(tau, J.T @ wrench, rtol=1e-12, atol=1e-12)


def test_tip_load_derivative_matches_finite_differences(arm):
    q = random_q(arm, 2)
    _, G = tip_load_torque(arm, q, force=FORCE, moment=MOMENT)
    h = 1e-6
    fd = np.empty_like(G)
    for k in range(arm.nv):
        dq = np.zeros(arm.nv)
        dq[k] = h
        plus, minus = tip_load_torque(arm, q + dq, force=FORCE)[0], tip_load_torque(arm, q - dq, force=FORCE)[0]
        fd[:, k] = (plus - minus) / (2 * h)
    np.testing.assert_allclose(G, fd, rtol=1e-7, atol=1e-8)
    np.testing.assert_array_equal(G, G.T)


def test_torque_balance_is_minus_the_gradient_of_the_potential(arm):
    q = random_q(arm, 3)
    u = np.array([0.4, -0.9, 0.25])
    tau, _ = tip_load_torque(arm, q, force=FORCE, moment=MOMENT)
    r = -arm.stiffness * np.sin(q) + tau + arm.B @ u
    h = 1e-6

    def pi(q):
        return potential_energy(arm, q, force=FORCE, moment=MOMENT, motor_torque=u)

    grad = np.array([(pi(q + h * e) - pi(q - h * e)) / (2 * h) for e in np.eye(arm.nv)])
    np.testing.assert_allclose(-grad, r, rtol=1e-6, atol=1e-7)


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_end_moment_equilibrium_is_the_closed_form_chain(discretization):
    """Under an end couple every spring carries M: kappa sin(phi) = M (the clamp spring 2 kappa)."""
    n, M = 24, np.pi * EI / L  # the half circle
    arm = single_link(segments=n, discretization=discretization)
    eq = static_equilibrium(arm, moment=M)
    kappa = EI / (L / n)
    phi = np.full(n - 1, np.arcsin(M / kappa))
    if discretization == "second_order":
        phi = np.concatenate([[np.arcsin(M / (2 * kappa))], phi])
    rods = np.cumsum(np.concatenate([[0.0], phi])) if discretization == "paper" else np.cumsum(phi)
    tip = (L / n) * np.array([np.sum(np.cos(rods)), np.sum(np.sin(rods))])
    np.testing.assert_allclose(eq.tip, tip, atol=1e-12)
    assert eq.residual <= 1e-9 * M
    np.testing.assert_allclose(eq.motor_torque, [-M], rtol=1e-9)  # the clamp holds the couple
    assert eq.tip_rotation == pytest.approx(rods[-1], abs=1e-8)


def test_free_motor_aligns_the_link_with_a_pulling_force():
    arm = single_link(segments=10, discretization="paper")
    angle = 1.0
    eq = static_equilibrium(arm, force=20.0 * np.array([np.cos(angle), np.sin(angle)]), motors="free")
    np.testing.assert_allclose(eq.q[arm.motor_v], [angle], atol=1e-10)
    np.testing.assert_allclose(np.delete(eq.q, arm.motor_v), 0.0, atol=1e-10)
    np.testing.assert_allclose(eq.tip, L * np.array([np.cos(angle), np.sin(angle)]), atol=1e-12)


def test_free_motors_under_the_holding_torques_find_the_locked_equilibrium(three_link_arm):
    arm = ArmModel.from_params(three_link_arm)
    locked = static_equilibrium(arm, force=(0.0, -4.0), moment=0.3)
    free = static_equilibrium(arm, force=(0.0, -4.0), moment=0.3, motors="free", motor_torque=locked.motor_torque)
    np.testing.assert_allclose(free.q, locked.q, atol=1e-8)
    assert free.residual <= 1e-8


def test_unbalanced_free_motor_has_no_equilibrium():
    arm = single_link(segments=4, discretization="paper")
    with pytest.raises(ValueError, match="no static equilibrium found"):
        static_equilibrium(arm, motors="free", motor_torque=[1.0], max_iterations=10)


def test_bad_arguments_are_named():
    arm = single_link(segments=4, discretization="paper")
    with pytest.raises(ValueError, match="force"):
        static_equilibrium(arm, force=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="motor_torque needs motors='free'"):
        static_equilibrium(arm, motor_torque=[1.0])
    with pytest.raises(ValueError, match="motor_torque must be finite with shape"):
        static_equilibrium(arm, motors="free", motor_torque=[1.0, 2.0])
    with pytest.raises(ValueError, match="nothing moves"):
        static_equilibrium(single_link(segments=1, discretization="paper"))


def test_nodes_of_a_straight_link_are_evenly_spaced():
    arm = single_link(segments=5, discretization="paper")
    points = arm.nodes(arm.neutral())[:, :2]
    np.testing.assert_allclose(points, np.column_stack([np.linspace(0.0, L, 6), np.zeros(6)]), atol=1e-15)


# --------------------------------------------------------------------------------------
# Large deflection of one paper link against the elastica
# --------------------------------------------------------------------------------------


def test_tip_force_at_three_second_order_within_a_tenth_of_a_percent():
    """P L^2 / EI = 3, 99 rods; the paper variant is reported beside it (about 0.68 % of L)."""
    errors = {
        d: elastica_comparison(discretization=d, kind="tip_force", loads=3.0, segments=99).tip_error[0]
        for d in ("paper", "second_order")
    }
    assert errors["second_order"] <= 1e-3, errors
    assert 5e-3 <= errors["paper"] <= 1e-2, errors


@pytest.mark.parametrize(("discretization", "band"), [("paper", (0.9, 1.1)), ("second_order", (1.8, 2.2))])
@pytest.mark.parametrize(("kind", "load"), [("tip_force", 10.0), ("end_moment", np.pi)])
def test_elastica_convergence_order(discretization, band, kind, load):
    study = elastica_comparison(discretization=discretization, kind=kind, loads=load, segments=(10, 20, 40))
    assert band[0] <= study.order <= band[1], study.tip_error


def test_large_force_stays_on_the_principal_branch():
    arm = single_link(segments=30, discretization="second_order")
    P = 10.0 * EI / L**2
    eq = static_equilibrium(arm, force=(0.0, -P))
    exact = elastica_tip_force(length=L, EI=EI, force=P)
    assert np.linalg.norm(eq.tip - exact.tip) / L < 2e-3
    assert np.all(np.diff(np.cumsum(eq.q)) <= 0)  # the tangent turns monotonically towards the force


@pytest.mark.slow
@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_elastica_orders_over_5_to_200_rods_and_three_loads(discretization):
    """n = 5 .. 200 for P L^2 / EI = 1, 3, 10 and the half-circle couple."""
    band = (0.9, 1.1) if discretization == "paper" else (1.8, 2.2)
    segments = (5, 10, 20, 40, 99, 200)
    for kind, load in [("tip_force", 1.0), ("tip_force", 3.0), ("tip_force", 10.0), ("end_moment", np.pi)]:
        study = elastica_comparison(discretization=discretization, kind=kind, loads=load, segments=segments)
        assert band[0] <= study.order <= band[1], (kind, load, study.tip_error)


def test_a_urdf_without_end_frames_is_refused():
    link = (
        '<link name="{0}"><inertial><mass value="1"/>'
        '<inertia ixx="0" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>'
    )
    joint = (
        '<joint name="j" type="revolute"><parent link="base"/><child link="rod"/><axis xyz="0 0 1"/>'
        '<limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
    )
    arm = ArmModel.from_urdf(f'<robot name="r">{link.format("base")}{link.format("rod")}{joint}</robot>')
    with pytest.raises(ValueError, match="no link"):
        static_equilibrium(arm, force=(0.0, 1.0), motors="free")
