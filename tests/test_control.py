"""Controllers (flexarm_pin.control.controllers): tables, PD feedback of eq. 19 and sums."""

from __future__ import annotations

import numpy as np
import pytest
from test_feedback import ExplicitOnly

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams, paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.feedback import ControllerSum
from flexarm_pin.simulation.integrate import SimulationDiverged, simulate
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive, Fixed

RNG = np.random.default_rng(11)


def test_torque_table_interpolates_and_is_zero_outside(tmp_path):
    table = TorqueTable([0.0, 1.0, 3.0], [[0.0, 1.0], [2.0, 1.0], [0.0, -3.0]])
    np.testing.assert_allclose(table(0.5), [1.0, 1.0])
    np.testing.assert_allclose(table(2.0), [1.0, -1.0])
    np.testing.assert_allclose(table(3.0), [0.0, -3.0])
    assert np.all(table(-0.1) == 0.0) and np.all(table(3.1) == 0.0)
    table.to_csv(tmp_path / "tau.csv")
    back = TorqueTable.from_csv(tmp_path / "tau.csv")
    np.testing.assert_array_equal(back.tau, table.tau)


def test_tables_interpolate_as_the_numpy_formula_bit_for_bit():
    """tau[k] + (t - t[k]) slope[k] with numpy, equal to the table's float arithmetic to the bit, at
    random times (floats and numpy scalars, as the integrator passes both), the knots and the ends."""
    t = np.concatenate([[0.0], np.sort(RNG.uniform(0.0, 2.0, 48)), [2.0]])
    tau, dtheta = RNG.normal(size=(50, 3)), RNG.normal(size=(50, 3))
    table, reference = TorqueTable(t, tau), JointReference(t, tau, dtheta)
    slope, rate = (np.diff(x, axis=0) / np.diff(t)[:, None] for x in (tau, dtheta))
    for x in [*RNG.uniform(0.0, 2.0, 200), t[0], t[17], t[-1]]:
        k = min(int(np.searchsorted(t, x, side="right")) - 1, len(t) - 2)
        want = tau[k] + (x - t[k]) * slope[k]
        np.testing.assert_array_equal(table(float(x)), want)
        np.testing.assert_array_equal(table(np.float64(x)), want)
        theta, w = reference(np.float64(x))
        np.testing.assert_array_equal(theta, want)
        np.testing.assert_array_equal(w, dtheta[k] + (x - t[k]) * rate[k])


def test_joint_reference_interpolates_and_holds_its_ends():
    t = np.array([0.0, 0.5, 1.0])
    ref = JointReference(t, [[0.0, 1.0], [1.0, 1.0], [1.0, 3.0]], [[2.0, 0.0], [0.0, 0.0], [0.0, 4.0]])
    theta, dtheta = ref(0.25)
    np.testing.assert_allclose(theta, [0.5, 1.0])
    np.testing.assert_allclose(dtheta, [1.0, 0.0])
    np.testing.assert_allclose(ref(2.0)[0], [1.0, 3.0])
    np.testing.assert_allclose(ref(-1.0)[1], [2.0, 0.0])


def test_joint_pd_is_eq_19_feedback_on_the_motor_joints():
    motor_v = np.array([0, 3])
    t = np.linspace(0, 1, 11)
    theta_d, dtheta_d = RNG.normal(size=(11, 2)), RNG.normal(size=(11, 2))
    pd = JointPD(JointReference(t, theta_d, dtheta_d), motor_v, kp=(25.0, 22.0), kd=(0.42, 0.22))
    q, v = RNG.normal(size=6), RNG.normal(size=6)
    want = np.array([25.0, 22.0]) * (theta_d[4] - q[[0, 3]]) + np.array([0.42, 0.22]) * (dtheta_d[4] - v[[0, 3]])
    np.testing.assert_allclose(pd(0.4, q, v), want, rtol=1e-12)


def test_controller_sum_adds_feedforward_and_feedback():
    t = np.linspace(0, 1, 3)
    ff = TorqueTable(t, [[1.0, 2.0]] * 3)
    pd = JointPD(JointReference(t, np.ones((3, 2)), np.zeros((3, 2))), [0, 1], kp=(2.0, 3.0), kd=(0.0, 0.0))
    np.testing.assert_allclose(ControllerSum((ff, pd))(0.5, np.zeros(2), np.zeros(2)), [3.0, 5.0])


def test_pd_on_a_rigid_one_link_arm_is_the_damped_oscillator():
    """One rod, no springs: J theta'' = K_P (theta_d - theta) - K_D theta', a step to theta_d."""
    link = LinkParams(length=0.5, segments=1, mass=0.4, hub_mass=1.0, hub_inertia=0.1)
    payload = PayloadParams(mass=0.1, inertia=0.005)
    arm = ArmModel.from_params(ArmParams(links=(link,), payload=payload))
    inertia = link.hub_inertia + link.mass / 2 * link.length**2 + payload.mass * link.length**2 + payload.inertia
    kp, kd, step = 4.0, 0.3, 0.2
    ref = JointReference(np.array([0.0, 10.0]), np.full((2, 1), step), np.zeros((2, 1)))
    traj = simulate(arm, duration=2.0, controller=JointPD(ref, arm.motor_v, kp=[kp], kd=[kd]))
    zeta, wn = kd / (2 * np.sqrt(kp * inertia)), np.sqrt(kp / inertia)
    wd = wn * np.sqrt(1 - zeta**2)
    t = traj.t
    want = step * (1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta * wn / wd * np.sin(wd * t)))
    np.testing.assert_allclose(traj.q[:, 0], want, atol=2e-4 * step)
    np.testing.assert_allclose(traj.u[:, 0], kp * (step - traj.q[:, 0]) - kd * traj.v[:, 0], atol=1e-2 * kp * step)


def test_implicit_pd_is_the_explicit_closed_loop_of_eq_19():
    """The stepper's implicit PD feedback vs the plain controller under scipy's Radau, friction and cogging on."""
    arm = ArmModel.from_params(paper_arm(segments=4))
    t = np.linspace(0, 0.3, 31)
    ff = TorqueTable(t, np.stack([3 * np.sin(8 * t), np.sin(11 * t)], axis=1))
    ref = JointReference(t, np.stack([0.5 * t, -0.3 * t], axis=1), np.tile([0.5, -0.3], (31, 1)))
    pd = JointPD(ref, arm.motor_v, kp=(25.0, 22.0), kd=(0.42, 0.22))
    dist = Disturbances.paper()
    loop = ControllerSum((ff, pd))
    fast = simulate(arm, controller=loop, duration=0.3, disturbances=dist)
    slow = simulate_reference(arm, duration=0.3, controller=loop, disturbances=dist, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm.ends_trajectory(fast.q), arm.ends_trajectory(slow.q), atol=2e-6)
    np.testing.assert_allclose(fast.u, slow.u, atol=2e-3)
    # the recorded torque is eq. 19 itself at every sample
    want = np.array([ff(tk) + pd(tk, qk, vk) for tk, qk, vk in zip(fast.t, fast.q, fast.v, strict=True)])
    np.testing.assert_allclose(fast.u, want, rtol=1e-12, atol=1e-12)


def test_declared_feedback_keeps_large_steps_stable():
    """The paper's gains on a 2 x 20 arm, fixed 1 ms steps: the rate feedback across link 1's light
    last rod diverges when the stepper cannot see it (a plain callable), not when JointPD declares it."""
    arm = ArmModel.from_params(paper_arm(segments=20))
    t = np.linspace(0, 0.3, 31)
    ref = JointReference(t, np.stack([0.5 * t, -0.3 * t], axis=1), np.tile([0.5, -0.3], (31, 1)))
    pd = JointPD(ref, arm.motor_v, kp=(25.0, 22.0), kd=(4.2, 2.2))
    implicit = simulate(arm, controller=ControllerSum((pd,)), duration=0.3, stepping=Fixed(1e-3))
    assert implicit.status == "ok" and np.max(np.abs(implicit.v)) < 1.0  # rad/s; the motors follow 0.5 and -0.3
    adaptive = simulate(arm, controller=pd, duration=0.3, stepping=Adaptive(tol=1e-7))  # tight; checked against Radau above
    np.testing.assert_allclose(arm.ends_trajectory(implicit.q), arm.ends_trajectory(adaptive.q), atol=1e-4)
    explicit = ExplicitOnly(pd)  # declares no feedback: the stepper cannot see it
    with pytest.raises(SimulationDiverged):
        simulate(arm, controller=explicit, duration=0.3, stepping=Fixed(1e-3))
    # a plain callable gets its gains estimated by finite differences: as stable as the declared PD
    plain = simulate(arm, controller=lambda t, q, v: pd(t, q, v), duration=0.3, stepping=Fixed(1e-3))
    np.testing.assert_allclose(plain.q, implicit.q, rtol=0, atol=1e-9)


def test_feedback_gains_of_sums_add_up():
    t = np.linspace(0, 1, 3)
    ref = JointReference(t, np.zeros((3, 2)), np.zeros((3, 2)))
    a = JointPD(ref, [0, 2], kp=(1.0, 2.0), kd=(0.5, 0.25))
    b = JointPD(ref, [0, 2], kp=(3.0, 4.0), kd=(1.0, 1.0))
    motor_v, kp, kd = ControllerSum((TorqueTable(t, np.zeros((3, 2))), a, b)).feedback_gains()
    np.testing.assert_array_equal(motor_v, [0, 2])
    np.testing.assert_allclose(kp, [4.0, 6.0])
    np.testing.assert_allclose(kd, [1.5, 1.25])
    assert ControllerSum((TorqueTable(t, np.zeros((3, 2))),)).feedback_gains() is None
    with pytest.raises(ValueError, match="different motor joints"):
        ControllerSum((a, JointPD(ref, [0, 1], kp=(1.0, 1.0), kd=(1.0, 1.0)))).feedback_gains()


def test_user_errors_are_value_errors():
    t = np.linspace(0, 1, 3)
    ref = JointReference(t, np.zeros((3, 2)), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="kd must hold 2 values"):
        JointPD(ref, [0, 1], kp=(1.0, 1.0), kd=(1.0,))
    with pytest.raises(ValueError, match="kp must be finite and non-negative"):
        JointPD(ref, [0, 1], kp=(1.0, -1.0), kd=(1.0, 1.0))
    with pytest.raises(ValueError, match="motor_v must have shape"):
        JointPD(ref, [0], kp=(1.0, 1.0), kd=(1.0, 1.0))
    with pytest.raises(ValueError, match="dtheta of shape"):
        JointReference(t, np.zeros((3, 2)), np.zeros((3, 3)))
    with pytest.raises(ValueError, match="strictly increasing"):
        TorqueTable([0.0, 0.0], [[1.0], [1.0]])
    with pytest.raises(ValueError, match="at least one part"):
        ControllerSum(())
    arm = ArmModel.from_params(paper_arm(segments=2))
    with pytest.raises(ValueError, match="but the arm's motors are"):
        simulate(arm, controller=JointPD(ref, [0, 1], kp=(1.0, 1.0), kd=(1.0, 1.0)), duration=0.1)  # motors are 0, 2
