"""Rigid reference torques (flexarm_pin.rigid) against the closed-form 2R dynamics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from flexarm_pin.model import ArmModel
from flexarm_pin.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.rigid import RigidArm, rigid_torques
from flexarm_pin.trajectories import joint_desired, linear_path

# Deliberately unequal links so that a swapped or dropped term shows.
LINK1 = LinkParams(length=0.6, segments=4, mass=0.5, hub_mass=1.3, hub_inertia=0.07)
LINK2 = LinkParams(length=0.4, segments=3, mass=0.3, hub_mass=0.8, hub_inertia=0.02)
PAYLOAD = PayloadParams(mass=0.15, inertia=0.004)


def two_r_torques(link1, link2, payload, theta, dtheta, ddtheta):
    """Closed-form 2R inverse dynamics of the lumped masses (eqs. 6-8, MODEL.md), by hand.

    Body a turns with theta_1 about the base and carries link 1's nodes, the elbow's
    point masses (hub 2, link 2's start node) and rotor 1; body b turns with
    theta_1 + theta_2 about the elbow and carries link 2's other nodes, rotor 2 and
    the payload.  m_b, s_b, I_b: mass, first and second moment of body b about the elbow.
    """

    def nodes(link):
        n, eta = link.segments, link.length / link.segments
        x = eta * np.arange(n + 1)
        m = np.array([link.mass / (2 * n)] + [link.mass / n] * (n - 1) + [link.mass / (2 * n)])
        return x, m

    xa, ma = nodes(link1)
    xb, mb = nodes(link2)
    l1, l2 = link1.length, link2.length
    elbow_mass = link2.hub_mass + mb[0]
    i_a = link1.hub_inertia + np.sum(ma * xa**2) + elbow_mass * l1**2
    m_b = np.sum(mb[1:]) + payload.mass
    s_b = np.sum(mb[1:] * xb[1:]) + payload.mass * l2
    i_b = link2.hub_inertia + payload.inertia + np.sum(mb[1:] * xb[1:] ** 2) + payload.mass * l2**2
    c2, s2 = np.cos(theta[:, 1]), np.sin(theta[:, 1])
    m11 = i_a + i_b + m_b * l1**2 + 2.0 * s_b * l1 * c2
    m12 = i_b + s_b * l1 * c2
    h = s_b * l1 * s2
    d1, d2 = dtheta[:, 0], dtheta[:, 1]
    tau1 = m11 * ddtheta[:, 0] + m12 * ddtheta[:, 1] - h * (2.0 * d1 * d2 + d2**2)
    tau2 = m12 * ddtheta[:, 0] + i_b * ddtheta[:, 1] + h * d1**2
    return np.stack([tau1, tau2], axis=1)


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_rigid_inverse_dynamics_matches_closed_form_2r(discretization):
    links = tuple(dataclasses.replace(l, discretization=discretization) for l in (LINK1, LINK2))
    rigid = RigidArm.from_arm(ArmModel.from_params(ArmParams(links=links, payload=PAYLOAD)))
    assert rigid.n_motors == 2
    rng = np.random.default_rng(7)
    theta, dtheta, ddtheta = (rng.uniform(-3, 3, (20, 2)) for _ in range(3))
    want = two_r_torques(LINK1, LINK2, PAYLOAD, theta, dtheta, ddtheta)
    np.testing.assert_allclose(rigid.inverse_dynamics(theta, dtheta, ddtheta), want, rtol=1e-12, atol=1e-12)


def test_rigid_torques_follow_the_desired_joint_path():
    arm = ArmModel.from_params(ArmParams(links=(LINK1, LINK2), payload=PAYLOAD))
    path = linear_path(LINK1.length, LINK2.length, t_f=0.8, extension=0.2)
    t = np.linspace(0.0, path.duration, 101)
    tau = rigid_torques(arm, path, t)
    np.testing.assert_allclose(tau, two_r_torques(LINK1, LINK2, PAYLOAD, *joint_desired(path, t)), atol=1e-12)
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
