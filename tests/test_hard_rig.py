"""The independent hard rig (tests/rigs/hard_rig.py: its own Lagrange equations and Radau) against the package.

The same arm (a 2 x 8-rod chain, a heavy elbow body, compliant drives at both motors, a 0.4 degree
tilt) under the same torque table, from the same start: the package's static equilibrium equals
the rig's, and the package's Radau reference (Pinocchio's forward dynamics) follows the rig's
motor angles and root moments.  Agreement checks both: they share no code.
"""

from __future__ import annotations

import numpy as np
import pytest
from rigs.hard_rig import PHI, Chain, Rig, ar1_noise, arm_table, equilibrium, integrate, lowpass, pd_torque

from flexarm_pin.config.files import arm_from_dict
from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.sensors import root_moment
from flexarm_pin.simulation.reference import simulate_reference

DURATION = 1.5  # s: both drive modes and the first bending modes ring through several periods
DT = 1e-3  # s, the torque table's step and the compared samples
# Both integrators run at relative tolerance 1e-9 to 1e-10 (angles about 0.3 rad): their
# difference stays near 1e-8 rad when the physics is the same; a wrong mass, inertia or spring
# law of either moves the angles by 1e-4 rad or more within the run.
ANGLE_TOL = 1e-6  # rad
MOMENT_TOL = 1e-6  # relative to the root moments' peak


@pytest.fixture(scope="module")
def crossed():
    rig = Rig()
    chain = Chain(rig)
    times = np.arange(int(round(DURATION / DT)) + 1) * DT
    q0 = equilibrium(chain, lambda q: pd_torque(rig, chain, 0.0, q, np.zeros_like(q)))
    # the closed loop gives a realistic torque table; both then run open loop through it
    q, v = integrate(chain, lambda t, q, v: pd_torque(rig, chain, t, q, v), q0, times, pd=True)
    tau = np.array([pd_torque(rig, chain, t, a, b) for t, a, b in zip(times, q, v, strict=True)])
    table = TorqueTable(times, tau)
    q_rig, _ = integrate(chain, lambda t, q, v: np.array([np.interp(t, times, tau[:, i]) for i in range(2)]), q0, times,
                         pd=False)  # fmt: skip
    arm = ArmModel.from_params(arm_from_dict(arm_table(rig)))
    q_start, _ = initial_state(arm, equilibrium=True, controller=table)
    run = simulate_reference(arm, table, duration=DURATION, output_dt=DT, q0=q0, rtol=1e-10, atol=1e-10)
    return chain, arm, q0, q_start, q_rig, run


@pytest.mark.slow  # the crossed runs take about 35 s of one core
def test_the_joint_order_and_the_start_equilibrium_agree(crossed):
    chain, arm, q0, q_start, _, _ = crossed
    assert arm.nv == chain.nb
    assert list(arm.motor_v) == chain.motors
    # the start: the PD's hold torque against the tilt; the package's equilibrium under the same torque
    assert np.max(np.abs(q0)) > 1e-4  # the tilt bends the arm measurably
    assert np.max(np.abs(q_start - q0)) < 1e-9


@pytest.mark.slow  # the crossed runs take about 35 s of one core
def test_the_package_follows_the_rigs_motor_angles_and_root_moments(crossed):
    chain, arm, _, _, q_rig, run = crossed
    theta_rig, theta_pkg = q_rig[:, chain.motors], run.q[:, arm.motor_v]
    assert np.ptp(theta_rig, axis=0).min() > 0.05  # both motors move
    angle_error = np.max(np.abs(theta_pkg - theta_rig))
    print(f"max motor angle difference: {angle_error:.3g} rad")
    assert angle_error < ANGLE_TOL
    assert np.max(np.abs(run.q - q_rig)) < ANGLE_TOL  # every joint, the drives' twists and the bending
    m_rig, m_pkg = chain.root_moments(q_rig), root_moment(arm, run.q)
    moment_error = np.max(np.abs(m_pkg - m_rig)) / np.max(np.abs(m_rig))
    print(f"max root moment difference: {moment_error:.3g} of the peak")
    assert moment_error < MOMENT_TOL


def test_the_gauges_filter_is_a_2_hz_second_order_butterworth():
    """The rig's analogue low-pass against the closed form of w^2 / (s^2 + 2 zeta w s + w^2), zeta = 1 / sqrt(2),
    w = 2 pi 2 Hz, for the input lsim sees: a unit step reached by a linear ramp over the first sample,
    (R(t) - R(t - h)) / h with the ramp response
    R(t) = t - 2 zeta / w + exp(-zeta w t) (2 zeta / w cos(w_d t) + (2 zeta^2 - 1) / w_d sin(w_d t))."""
    rig = Rig()
    assert rig.filter_hz == 2.0
    h = 1e-3
    t = np.arange(0.0, 3.0, h)
    y = lowpass(rig, t, np.where(t > 0, 1.0, 0.0))
    w, zeta = 2 * np.pi * 2.0, 1 / np.sqrt(2.0)
    wd = w * np.sqrt(1 - zeta**2)

    def ramp(x):
        x = np.maximum(x, 0.0)
        return (
            x - 2 * zeta / w + np.exp(-zeta * w * x) * (2 * zeta / w * np.cos(wd * x) + (2 * zeta**2 - 1) / wd * np.sin(wd * x))
        )

    exact = (ramp(t) - ramp(t - h)) / h
    assert np.max(np.abs(y - exact)) < 1e-6
    assert abs(exact[-1] - 1) < 1e-6  # unit gain at rest


def test_the_gauges_noise_is_ar1_with_phi_0_9():
    """200 000 seeded samples: lag-1 autocorrelation 0.9 (its sampling spread sqrt((1 - phi^2) / n) = 1e-3),
    standard deviation as asked (spread about sqrt((1 + phi^2) / (1 - phi^2) / (2 n)) = 1e-2 relative)."""
    assert PHI == 0.9
    e = ar1_noise(np.random.default_rng(3), 0.5, 200_000)
    rho = float(np.corrcoef(e[1:], e[:-1])[0, 1])
    assert abs(rho - 0.9) < 5e-3
    assert abs(np.std(e) / 0.5 - 1) < 0.05
