"""Gravity in the plane of motion: a rigid link with an offset payload swings as the closed-form
compound pendulum, a torque-free undamped arm keeps its energy, statics and modes about the
hanging equilibrium match the pendulum's closed form, and linearizing off equilibrium is refused."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from analytical import compound_pendulum

from flexarm_pin.config.files import arm_from_dict
from flexarm_pin.control.rigid import RigidArm
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.statics import static_equilibrium
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.validation import energy_balance

G = (0.0, -9.81)  # m/s^2
ROD = dict(length=0.5, mass=0.4, hub_inertia=0.01)
PAYLOAD = dict(mass=0.2, inertia=0.002, offset=(0.05, 0.03))


def pendulum_arm(gravity=G) -> ArmModel:
    return ArmModel.from_params(
        ArmParams(links=(LinkParams(rigid=True, **ROD),), payload=PayloadParams(**PAYLOAD), gravity=gravity)
    )


def pendulum(t, theta0):
    return compound_pendulum(
        length=ROD["length"], mass=ROD["mass"], hub_inertia=ROD["hub_inertia"], payload_mass=PAYLOAD["mass"],
        payload_inertia=PAYLOAD["inertia"], offset=PAYLOAD["offset"], gravity=G, theta0=theta0, t=t,
    )  # fmt: skip


def test_rigid_link_with_offset_payload_swings_as_the_compound_pendulum():
    arm = pendulum_arm()
    run = simulate(arm, duration=2.0, q0=[0.3])
    exact = pendulum(run.t, 0.3)
    assert np.ptp(exact) > 3.0  # a large swing through the hanging position
    assert np.max(np.abs(run.q[:, 0] - exact)) < 1e-6


def test_horizontal_arm_is_unchanged_by_normal_gravity():
    """Without ``gravity`` the plane is horizontal: Pinocchio's -z gravity does no work."""
    run = simulate(pendulum_arm(gravity=None), duration=0.2, q0=[0.3])
    np.testing.assert_allclose(run.q[:, 0], 0.3, atol=1e-14)


def test_undamped_torque_free_arm_keeps_its_energy_under_gravity():
    link = LinkParams(segments=10, damping=0.0, discretization="second_order")
    arm = ArmModel.from_params(ArmParams(links=(link, link), gravity=G))
    run = simulate(arm, duration=2.0)
    balance = energy_balance(arm, run, disturbances=Disturbances())
    energy = balance.kinetic + balance.elastic + balance.gravitational
    assert np.max(balance.kinetic) > 5.0  # J: the arm falls and swings
    assert np.max(np.abs(energy - energy[0])) < 1e-3 * np.max(balance.kinetic)


def test_hanging_equilibrium_and_its_frequency_are_the_pendulums():
    arm = pendulum_arm()
    eq = static_equilibrium(arm, motors="free")
    r = np.array([ROD["length"] + PAYLOAD["offset"][0], PAYLOAD["offset"][1]])
    s = ROD["mass"] * np.array([ROD["length"] / 2, 0.0]) + PAYLOAD["mass"] * r
    hanging = -np.pi / 2 - np.arctan2(s[1], s[0])  # first moment s straight down
    assert eq.q[0] == pytest.approx(hanging, abs=1e-9)
    inertia = ROD["hub_inertia"] + ROD["mass"] * ROD["length"] ** 2 / 3 + PAYLOAD["inertia"] + PAYLOAD["mass"] * r @ r
    omega = np.sqrt(np.linalg.norm(s) * 9.81 / inertia)
    modes = natural_modes(arm, motors="free", q=eq.q, count=1)
    assert modes.omega[0] == pytest.approx(omega, rel=1e-9)


def test_modes_off_equilibrium_say_how_to_find_it():
    link = LinkParams(segments=6)
    arm = ArmModel.from_params(ArmParams(links=(link,), gravity=G))
    with pytest.raises(ValueError, match=r"static_equilibrium.*--equilibrium"):
        natural_modes(arm)
    eq = static_equilibrium(arm)
    assert natural_modes(arm, q=eq.q, count=2).frequencies_hz[0] > 0


def test_rigid_torques_include_gravity():
    """tau_0 by RNEA on the rigid model holds the link still against its weight: m g (s x g)."""
    arm = pendulum_arm()
    tau = RigidArm.from_arm(arm).inverse_dynamics([[0.0]], [[0.0]], [[0.0]])[0, 0]
    r = np.array([ROD["length"] + PAYLOAD["offset"][0], PAYLOAD["offset"][1]])
    s = ROD["mass"] * np.array([ROD["length"] / 2, 0.0]) + PAYLOAD["mass"] * r
    assert tau == pytest.approx(9.81 * s[0], rel=1e-12)


@pytest.mark.parametrize(
    "table, word",
    [
        ({"gravity": [0.0]}, "gravity"),
        ({"gravity": [0.0, float("nan")]}, "gravity"),
        ({"gravity": "down"}, "gravity"),
        ({"payload": {"offset": [0.1, True]}}, "offset"),
        ({"links": [{"rigid": True, "segments": 3}]}, "segments"),
        ({"links": [{"rigid": True, "EI": 3.0}]}, "EI"),
        ({"links": [{"rigid": True, "damping": 0.1}]}, "damping"),
        ({"links": [{"rigid": "yes"}]}, "rigid"),
    ],
)
def test_bad_gravity_rigid_and_offset_keys_are_named(table, word):
    with pytest.raises(ValueError, match=word):
        arm_from_dict(table)


@pytest.mark.parametrize(
    "link",
    [LinkParams(rigid=True, length=0.5, mass=0.4), LinkParams(segments=6), LinkParams(segments=6, discretization="second_order")],
    ids=["rigid", "paper", "second_order"],
)
def test_mass_centre_and_inertia_of_an_offset_payload(link):
    """Pinocchio's centre of mass and the inertia about the motor axis of the straight arm, by hand:
    rod (uniform or lumped) + hub + payload at (L + along, across) with its own inertia."""
    payload = PayloadParams(mass=0.3, inertia=0.004, offset=(0.07, -0.05))
    arm = ArmModel.from_params(ArmParams(links=(link,), payload=payload))
    r_p = np.array([link.length + payload.offset[0], payload.offset[1]])
    total = link.mass + link.hub_mass + payload.mass
    com = (link.mass * np.array([link.length / 2, 0.0]) + payload.mass * r_p) / total
    data = arm.model.createData()
    np.testing.assert_allclose(pin_com(arm, data)[:2], com, rtol=1e-12, atol=1e-15)
    # rotary inertia about the motor axis with every joint locked: rod + hub + payload
    if link.rigid:
        rod = link.mass * link.length**2 / 3
    else:  # lumped nodes: m/n inside, m/(2n) at both ends, at k L / n
        n = link.segments
        x = np.arange(n + 1) * link.length / n
        w = np.full(n + 1, link.mass / n)
        w[[0, -1]] /= 2
        rod = float(w @ x**2)
    inertia = rod + link.hub_inertia + payload.inertia + payload.mass * r_p @ r_p
    M = pin.crba(arm.model, data, arm.neutral())  # relative coordinates: the motor joint turns it all
    assert M[0, 0] == pytest.approx(inertia, rel=1e-12)


def pin_com(arm, data):
    return pin.centerOfMass(arm.model, data, arm.neutral())


def test_modes_command_under_gravity_asks_for_the_equilibrium(tmp_path):
    import json
    import subprocess
    import sys

    (tmp_path / "arm.toml").write_text("gravity = [0.0, -9.81]\n[[links]]\nsegments = 6\nEI = 2.0\n")

    def modes(*extra):
        cmd = [sys.executable, "-m", "flexarm_pin.cli", "modes", "arm.toml", "--count", "2", *extra]
        return subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)

    refused = modes()
    assert refused.returncode == 2 and "--equilibrium" in refused.stderr and len(refused.stderr.splitlines()) == 1
    sagged = modes("--equilibrium")
    assert sagged.returncode == 0, sagged.stderr
    arm = ArmModel.from_params(arm_from_dict({"gravity": [0.0, -9.81], "links": [{"segments": 6, "EI": 2.0}]}))
    expected = natural_modes(arm, q=static_equilibrium(arm).q, count=2).frequencies_hz
    np.testing.assert_allclose(json.loads(sagged.stdout)["frequencies_hz"], expected, rtol=1e-12)
