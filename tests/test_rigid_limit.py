"""The rigid limit: every pseudo-joint locked straight gives the closed-form 2R robot.

Pinocchio's ``buildReducedModel`` merges each link's rods (locked at q = 0) into one
rigid body; its inverse dynamics must equal ``analytical.rigid_2r``, whose equivalent
link masses, centres of mass and inertias are summed by hand from the lumped masses of
docs/model.md.  This is also the model of the rigid reference torque tau_0 (eq. 17).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest
from analytical import rigid_2r

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

RTOL = 1e-9


def locked(arm: ArmModel) -> pin.Model:
    """The arm with every joint but the motors locked at q = 0."""
    motors = {arm.model.names[j] for j in range(1, arm.model.njoints) if arm.model.names[j].endswith("_motor")}
    lock = [j for j in range(1, arm.model.njoints) if arm.model.names[j] not in motors]
    return pin.buildReducedModel(arm.model, lock, arm.neutral())


ARMS = {
    "paper_1": ArmParams(links=(LinkParams(segments=1), LinkParams(segments=1))),
    "paper_99": ArmParams(),
    "different_links": ArmParams(
        links=(
            LinkParams(length=0.7, segments=13, mass=0.6, hub_mass=1.4, hub_inertia=0.12),
            LinkParams(length=0.35, segments=6, mass=0.21, hub_mass=0.55, hub_inertia=0.031),
        ),
        payload=PayloadParams(mass=0.23, inertia=0.0071),
    ),
    "no_payload_second_order": ArmParams(
        links=(
            LinkParams(length=0.45, segments=8, discretization="second_order"),
            LinkParams(length=0.55, segments=9, mass=0.5, discretization="second_order"),
        ),
        payload=PayloadParams(mass=0.0, inertia=0.0),
    ),
}


@pytest.mark.parametrize("name", ARMS)
def test_locked_arm_rnea_equals_closed_form_2r(name):
    params = ARMS[name]
    reduced = locked(ArmModel.from_params(params))
    assert reduced.nq == reduced.nv == 2
    assert [reduced.names[j] for j in (1, 2)] == ["link1_motor", "link2_motor"]
    data = reduced.createData()
    rigid = rigid_2r(params)
    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        v = rng.normal(0.0, 3.0, 2)
        a = rng.normal(0.0, 10.0, 2)
        expected = rigid.inverse_dynamics(q, v, a)
        tau = pin.rnea(reduced, data, q, v, a)
        assert np.max(np.abs(tau - expected)) <= RTOL * np.max(np.abs(expected))


def test_locked_arm_mass_is_the_whole_arm():
    """Nothing lost in the merge: the reduced model's bodies carry every kilogram."""
    params = ARMS["different_links"]
    reduced = locked(ArmModel.from_params(params))
    total = sum(reduced.inertias[j].mass for j in range(reduced.njoints))
    assert total == pytest.approx(params.total_mass, rel=1e-12)


def test_closed_form_2r_is_not_trivially_matched():
    """A 1 % heavier payload in the closed form breaks the agreement (sensitivity)."""
    params = ARMS["different_links"]
    reduced = locked(ArmModel.from_params(params))
    data = reduced.createData()
    heavier = dataclasses.replace(params, payload=PayloadParams(mass=0.23 * 1.01, inertia=0.0071))
    q, v, a = np.array([0.3, 1.1]), np.array([0.5, -1.2]), np.array([2.0, -3.0])
    tau = pin.rnea(reduced, data, q, v, a)
    expected = rigid_2r(heavier).inverse_dynamics(q, v, a)
    assert np.max(np.abs(tau - expected)) > 1e-6 * np.max(np.abs(expected))
