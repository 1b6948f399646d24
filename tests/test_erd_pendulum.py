"""A foreign robot through the same code: example-robot-data's double pendulum.

The URDF has no flexarm names, so ``ArmModel`` makes every joint a motor with no
spring; its ``<dynamics damping>`` is read like ours.  The pendulum is vertical (joint
axes along x, links along z), so Pinocchio's gravity (-z) is kept and does work.

Energy check, with zero input and the damping removed (a modified copy of the URDF
text): the integrator is BDF2, second order, so the energy error of a smooth run is
C h^2.  We therefore require (a) the drift to shrink about 4x when dt halves (the error
is truncation error: an inconsistency in the model, e.g. a force that is not the
gradient of the potential, would give an h-independent drift and a ratio near 1), and
(b) the drift at the finer step to be small, under 0.25 % of the run's peak kinetic
energy (observed 0.16 %; the constant C is ~7.7e3 J/s^2 for this swing).
"""

from __future__ import annotations

import importlib.metadata
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import cumulative_trapezoid

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Adaptive, Fixed

Q0 = np.array([1.2, -0.6])  # rad, released from rest
DURATION = 2.0  # s


def double_pendulum_urdf() -> Path:
    """The installed package's ``double_pendulum.urdf`` (never a hard-coded path): from the
    distribution's file list (6.x wheels), else from the loader of older releases."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        files = []
    for f in files:
        if f.name == "double_pendulum.urdf" and Path(f.locate()).is_file():
            return Path(f.locate())
    try:
        from example_robot_data.robots_loader import DoublePendulumLoader
    except ImportError:
        pytest.skip("example-robot-data's double_pendulum.urdf not found")
    path = getattr(DoublePendulumLoader(), "df_path", None)
    if path is None or not Path(path).is_file():
        pytest.skip("example-robot-data's loader gives no double_pendulum.urdf")
    return Path(path)


@pytest.fixture(scope="module")
def urdf_text() -> str:
    return double_pendulum_urdf().read_text()


@pytest.fixture(scope="module")
def undamped(urdf_text) -> ArmModel:
    text, count = re.subn(r'damping="[^"]*"', 'damping="0"', urdf_text)
    assert count == 2
    return ArmModel.from_urdf(text)


def energy(model: pin.Model, data: pin.Data, q, v) -> float:
    return float(pin.computeKineticEnergy(model, data, q, v) + pin.computePotentialEnergy(model, data, q))


def energy_drift(arm: ArmModel, stepping) -> tuple[float, float]:
    """(max |E(t) - E(0)|, peak kinetic energy), J, of a zero-input run."""
    run = simulate(arm, duration=DURATION, output_dt=1e-2, q0=Q0, stepping=stepping)
    assert run.status == "ok"
    data = arm.model.createData()
    E = np.array([energy(arm.model, data, q, v) for q, v in zip(run.q, run.v, strict=True)])
    K = max(pin.computeKineticEnergy(arm.model, data, q, v) for q, v in zip(run.q, run.v, strict=True))
    return float(np.max(np.abs(E - E[0]))), float(K)


def test_all_joints_are_motors_without_springs(urdf_text):
    arm = ArmModel.from_urdf(urdf_text)
    assert arm.nv == 2
    np.testing.assert_array_equal(arm.motor_v, [0, 1])
    np.testing.assert_array_equal(arm.B, np.eye(2))
    np.testing.assert_array_equal(arm.stiffness, 0.0)
    assert arm.end_frames == ()


def test_damping_is_read_from_the_urdf(urdf_text):
    declared = [float(d.get("damping")) for d in ET.fromstring(urdf_text).iter("dynamics")]
    assert declared == [0.05, 0.05]  # nonzero: the energy test uses an undamped copy
    arm = ArmModel.from_urdf(urdf_text)
    np.testing.assert_array_equal(arm.damping, declared)


def test_gravity_is_kept_and_swings_the_pendulum(undamped):
    np.testing.assert_array_equal(undamped.model.gravity.linear, [0.0, 0.0, -9.81])
    a = forward_dynamics(undamped, Q0, np.zeros(2), np.zeros(2), np.zeros(2), Disturbances())
    assert np.max(np.abs(a)) > 1.0  # released away from the bottom, it accelerates


def test_forward_dynamics_applies_the_urdf_damping_once(urdf_text):
    arm = ArmModel.from_urdf(urdf_text)
    rng = np.random.default_rng(8)
    q, v, u = rng.normal(size=2), rng.normal(size=2), rng.normal(size=2)
    a = forward_dynamics(arm, q, v, u, np.zeros(2), Disturbances())
    expected = pin.aba(arm.model, arm.model.createData(), q, v, u - 0.05 * v)
    np.testing.assert_allclose(a, expected, rtol=1e-12, atol=1e-12)


def test_energy_conserved_to_second_order(undamped):
    coarse, _ = energy_drift(undamped, Fixed(1e-3, order=2))  # fixed steps
    fine, k_peak = energy_drift(undamped, Fixed(5e-4, order=2))
    assert 3.5 < coarse / fine < 4.6  # observed 4.22
    assert fine < 2.5e-3 * k_peak


def test_energy_conserved_to_third_order_with_bdf3(undamped):
    """No spring, so nothing undamped is stiff and BDF3 is stable: halving the step cuts the drift ~8x."""
    coarse, _ = energy_drift(undamped, Fixed(1e-3, order=3))
    fine, k_peak = energy_drift(undamped, Fixed(5e-4, order=3))
    assert 6.5 < coarse / fine < 9.5
    assert fine < 2.5e-4 * k_peak


def test_adaptive_energy_error_follows_the_tolerance(undamped):
    """Adaptive steps hold the local error (~ h^3) at tol, so h ~ tol^(1/3) and the global
    (second-order) energy error ~ tol^(2/3): 10x tighter tol, ~4.6x less drift."""
    loose, k_peak = energy_drift(undamped, Adaptive(1e-6, 0.01, order=2))
    tight, _ = energy_drift(undamped, Adaptive(1e-7, 0.01, order=2))
    assert 3.5 < loose / tight < 6.0  # observed 4.76
    assert tight < 2.5e-3 * k_peak


def test_damped_energy_loss_equals_dissipated_work(urdf_text):
    """With the URDF's damping: E(t) - E(0) = -integral of c |v|^2 (damping counted once)."""
    arm = ArmModel.from_urdf(urdf_text)
    run = simulate(arm, duration=DURATION, output_dt=1e-3, stepping=Fixed(2.5e-4), q0=Q0)
    data = arm.model.createData()
    E = np.array([energy(arm.model, data, q, v) for q, v in zip(run.q, run.v, strict=True)])
    dissipated = cumulative_trapezoid(np.sum(arm.damping * run.v**2, axis=1), run.t, initial=0.0)
    assert dissipated[-1] > 0.5  # J: the damping matters
    assert np.max(np.abs(E - E[0] + dissipated)) < 1e-3 * dissipated[-1]
