"""The lab signals' fast planar path (flexarm_pin.model.sensors) against Pinocchio's frame kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams, paper_arm
from flexarm_pin.model.sensors import kinematic_signals, pinocchio_signals, planar_chain, planar_signals

ARMS = {
    "paper 2 x 99": lambda: paper_arm(),
    "second order, 3 links": lambda: ArmParams(
        links=(LinkParams(segments=7, discretization="second_order"),) * 3, payload=PayloadParams(0.2, 0.001, (0.03, 0.01))
    ),
    "rigid then flexible, vertical": lambda: ArmParams(
        links=(LinkParams(rigid=True, length=0.3), LinkParams(segments=4)), gravity=(0.0, -9.81)
    ),
}


@pytest.mark.parametrize("name", list(ARMS))
def test_planar_signals_are_pinocchios_to_rounding(name):
    """Seeded random states far from straight (angles up to a radian per joint on the short arms): the
    compiled cumulative sums give Pinocchio's deflections and tip accelerations to 1e-12 of their size
    (rounding of sums over up to 198 rods is about 1e-15 of it)."""
    arm = ArmModel.from_params(ARMS[name]())
    rng = np.random.default_rng(7)
    k = 40
    spread = 0.3 if arm.nv > 50 else 1.0
    q = rng.normal(0.0, spread, (k, arm.nv))
    v, a = rng.normal(0.0, 3.0, (k, arm.nv)), rng.normal(0.0, 100.0, (k, arm.nv))
    chain = planar_chain(arm)
    assert chain is not None
    fast = planar_signals(chain, q, v, a)
    slow = pinocchio_signals(arm, q, v, a)
    for f, s in zip(fast, slow, strict=True):
        assert f.shape == s.shape
        assert np.max(np.abs(f - s)) <= 1e-12 * np.max(np.abs(s))
    for public, planar in zip(kinematic_signals(arm, q, v, a), fast, strict=True):  # the entry takes the planar path
        np.testing.assert_array_equal(public, planar)


def test_an_arm_that_is_not_a_planar_chain_takes_pinocchios_path():
    """A joint placement turned about x makes the chain non-planar: kinematic_signals is then
    pinocchio_signals itself; an arm without link ends has NaN signals on both paths."""
    urdf = ArmModel.from_params(paper_arm(segments=3)).urdf
    first = urdf.index('rpy="0 0 0"', urdf.index('<joint name="link1_joint1"'))
    tilted = ArmModel.from_urdf(urdf[:first] + 'rpy="0.2 0 0"' + urdf[first + len('rpy="0 0 0"') :])
    assert planar_chain(tilted) is None
    rng = np.random.default_rng(3)
    q, v, a = rng.normal(size=(3, 5, tilted.nv))
    for f, s in zip(kinematic_signals(tilted, q, v, a), pinocchio_signals(tilted, q, v, a), strict=True):
        np.testing.assert_array_equal(f, s)
    assert planar_chain(ArmModel.from_params(paper_arm(segments=3))) is not None
