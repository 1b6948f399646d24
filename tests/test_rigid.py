"""Rigid reference torques (flexarm_pin.control.rigid) against the hand-derived 2R dynamics of tests/analytical.py."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from analytical import rigid_2r

from flexarm_pin.control.rigid import RigidArm, rigid_torques
from flexarm_pin.control.trajectories import joint_desired, linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

# Deliberately unequal links so that a swapped or dropped term shows.
LINK1 = LinkParams(length=0.6, segments=4, mass=0.5, hub_mass=1.3, hub_inertia=0.07)
LINK2 = LinkParams(length=0.4, segments=3, mass=0.3, hub_mass=0.8, hub_inertia=0.02)
PAYLOAD = PayloadParams(mass=0.15, inertia=0.004)


def two_r_torques(arm: ArmParams, theta, dtheta, ddtheta) -> np.ndarray:
    """The hand-derived 2R inverse dynamics (tests/analytical.py) along a joint path, (K, 2)."""
    robot = rigid_2r(arm)
    return np.array([robot.inverse_dynamics(q, v, a) for q, v, a in zip(theta, dtheta, ddtheta, strict=True)])


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_rigid_inverse_dynamics_matches_closed_form_2r(discretization):
    links = tuple(dataclasses.replace(l, discretization=discretization) for l in (LINK1, LINK2))
    arm = ArmParams(links=links, payload=PAYLOAD)
    rigid = RigidArm.from_arm(ArmModel.from_params(arm))
    assert rigid.n_motors == 2
    rng = np.random.default_rng(7)
    theta, dtheta, ddtheta = (rng.uniform(-3, 3, (20, 2)) for _ in range(3))
    want = two_r_torques(arm, theta, dtheta, ddtheta)
    np.testing.assert_allclose(rigid.inverse_dynamics(theta, dtheta, ddtheta), want, rtol=1e-12, atol=1e-12)


def test_rigid_torques_follow_the_desired_joint_path():
    params = ArmParams(links=(LINK1, LINK2), payload=PAYLOAD)
    path = linear_path(LINK1.length, LINK2.length, t_f=0.8, extension=0.2)
    t = np.linspace(0.0, path.duration, 101)
    tau = rigid_torques(ArmModel.from_params(params), path, t)
    np.testing.assert_allclose(tau, two_r_torques(params, *joint_desired(path, t)), atol=1e-12)
    assert np.all(tau[t >= path.t_f] == 0.0)  # at rest at the held end point
    assert np.max(np.abs(tau)) > 0.1


def test_gravity_does_no_work_in_the_horizontal_plane():
    rigid = RigidArm.from_arm(ArmModel.from_params(ArmParams(links=(LINK1, LINK2))))
    theta = np.random.default_rng(1).uniform(-3, 3, (5, 2))
    np.testing.assert_array_equal(rigid.inverse_dynamics(theta, 0 * theta, 0 * theta), 0.0)


def test_bad_shapes_are_one_line_value_errors():
    rigid = RigidArm.from_arm(ArmModel.from_params(ArmParams(links=(LINK1, LINK2))))
    with pytest.raises(ValueError, match=r"dtheta must have shape \(K, 2\)"):
        rigid.inverse_dynamics(np.zeros((3, 2)), np.zeros((3, 3)), np.zeros((3, 2)))
    three = ArmModel.from_params(ArmParams(links=(LINK1, LINK2, LINK2)))
    with pytest.raises(ValueError, match="two-link arm"):
        rigid_torques(three, linear_path(0.6, 0.4), [0.0])
