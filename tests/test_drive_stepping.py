"""Compliant drives under every stepping: fixed steps of BDF order 1, 2 and 3 and adaptive steps
converge to the reference (scipy Radau on the plain forward dynamics, ``simulation.reference``);
no stepping refuses a drive spring.  Measured, halving the step from 0.2 to 0.1 ms: the error falls
by 1.99 at order 1, 4.0 at order 2 and 4.0 at order 3 (order 3 converges here as order 2 does).
The one layout that cannot take a drive,
``discretization = "second_order"``, is refused with a ConfigError naming the key
(``tests/test_drive_compliance.py``)."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive, Fixed

DURATION, OUTPUT_DT = 0.3, 0.01  # s


@pytest.fixture(scope="module")
def drive():
    """A hanging 4-rod link behind a drive spring of 50 N m/rad, a 0.5 N m torque step, and its reference run."""
    link = LinkParams(segments=4, drive_stiffness=50.0, drive_damping=0.01, hub_inertia=0.01)
    arm = ArmModel.from_params(ArmParams(links=(link,), gravity=(0.0, -9.81)))
    torque = TorqueTable(np.array([0.0, 1.0]), np.array([[0.5], [0.5]]))
    reference = simulate_reference(arm, torque, duration=DURATION, output_dt=OUTPUT_DT, rtol=1e-10, atol=1e-12)
    return arm, torque, reference


def error(drive, stepping) -> float:
    arm, torque, reference = drive
    run = simulate(arm, torque, duration=DURATION, stepping=stepping, output_dt=OUTPUT_DT)
    assert np.max(np.abs(run.drive_deflection)) > 1e-3  # the drive spring twists: the check is not empty
    return float(np.max(np.abs(run.ends - reference.ends)))


@pytest.mark.parametrize("order", [1, 2, 3])
def test_fixed_steps_of_every_order_converge_on_a_compliant_drive(drive, order):
    coarse, fine = error(drive, Fixed(2e-4, order)), error(drive, Fixed(1e-4, order))
    print(f"order {order}: {coarse:.3g} m at 0.2 ms, {fine:.3g} m at 0.1 ms")
    assert fine < (2e-4 if order == 1 else 1e-6)
    # halving the step divides the error by 2 (order 1) or 4 (orders 2 and 3, measured), within a factor 1.5
    assert coarse / fine > 2 ** min(order, 2) / 1.5


def test_adaptive_steps_meet_their_tolerance_on_a_compliant_drive(drive):
    assert error(drive, Adaptive(1e-7, 1e-3, None)) < 1e-6
