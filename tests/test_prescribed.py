"""Prescribed motor motion (flexarm_pin.simulation.prescribed, integrate): the driven joint is on its motion
to integrator precision whatever the step, its drive torque is Pinocchio's RNEA of the realized
motion, a rigid link driven along theta(t) is exactly on the rigid kinematics with the closed-form
torque, the fast path agrees with Radau, and the energy gained is the drive's work."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive, Fixed
from flexarm_pin.validation import energy_balance

G = (0.0, -9.81)
W = 2.0  # rad/s


def swing(t):
    """theta = 0.8 sin^2(W t) and its derivatives, rad."""
    return (
        np.array([0.8 * np.sin(W * t) ** 2]),
        np.array([0.8 * W * np.sin(2 * W * t)]),
        np.array([1.6 * W**2 * np.cos(2 * W * t)]),
    )


def flexible_link(**kw) -> ArmModel:
    link = LinkParams(segments=10, EI=2.0, discretization="second_order", **kw)
    return ArmModel.from_params(ArmParams(links=(link,), payload=PayloadParams(mass=0.1, inertia=0.001), gravity=G))


def angle_of(run, motor=0):
    return run.q[:, 0], np.array([swing(t)[0][motor] for t in run.t])


@pytest.mark.parametrize(
    "settings",
    [{}, {"stepping": Adaptive(max_dt=1e-2)}, {"stepping": Fixed(dt=1e-2), "output_dt": 1e-2}],
    ids=["default", "adaptive-10x-max-step", "fixed-10x-steps"],
)
def test_driven_hub_is_on_its_motion_to_integrator_precision(settings):
    arm = flexible_link()
    run = simulate(arm, duration=2.0, prescribed=PrescribedMotion((0,), swing), **settings)
    realized, prescribed = angle_of(run)
    assert np.max(np.abs(realized - prescribed)) < 1e-9
    assert np.ptp(run.q[:, 1]) > 0.01  # the link bends: the constraint is not a frozen arm


def test_drive_torque_is_the_rnea_of_the_realized_motion():
    arm = flexible_link()
    run = simulate(arm, duration=2.0, prescribed=PrescribedMotion((0,), swing))
    data = arm.model.createData()
    j = arm.motor_v[0]  # no spring, damper, friction or cogging on the motor joint
    rnea = np.array([pin.rnea(arm.model, data, q, v, a)[j] for q, v, a in zip(run.q, run.v, run.a, strict=True)])
    assert np.max(np.abs(run.u[:, 0] - rnea)) < 1e-6 * np.max(np.abs(rnea))


def test_rigid_link_driven_along_theta_is_on_the_rigid_kinematics():
    length, mass, hub_inertia = 0.5, 0.4, 0.01
    payload = PayloadParams(mass=0.2, inertia=0.002, offset=(0.05, 0.03))
    link = LinkParams(rigid=True, length=length, mass=mass, hub_inertia=hub_inertia)
    arm = ArmModel.from_params(ArmParams(links=(link,), payload=payload, gravity=G))
    run = simulate(arm, duration=2.0, prescribed=PrescribedMotion((0,), swing))
    theta = np.array([swing(t)[0][0] for t in run.t])
    ddtheta = np.array([swing(t)[2][0] for t in run.t])
    tip = length * np.column_stack([np.cos(theta), np.sin(theta)])
    assert np.max(np.abs(run_ends(arm, run)[:, -1] - tip)) < 1e-12
    # closed form: I_O theta'' + (s x g)-moment, s the first moment about the pivot
    r = np.array([length + payload.offset[0], payload.offset[1]])
    inertia = hub_inertia + mass * length**2 / 3 + payload.inertia + payload.mass * r @ r
    s = mass * np.array([length / 2, 0.0]) + payload.mass * r
    s_world = np.column_stack([np.cos(theta) * s[0] - np.sin(theta) * s[1], np.sin(theta) * s[0] + np.cos(theta) * s[1]])
    torque = inertia * ddtheta - (s_world[:, 0] * G[1] - s_world[:, 1] * G[0])
    assert np.max(np.abs(run.u[:, 0] - torque)) < 1e-6 * np.max(np.abs(torque))


def run_ends(arm, run):
    return arm.ends_trajectory(run.q)


def test_fast_path_agrees_with_radau_on_a_driven_flexible_link():
    arm = flexible_link()
    motion = PrescribedMotion((0,), swing)
    fast = simulate(arm, duration=0.5, prescribed=motion, stepping=Adaptive(tol=1e-8))
    slow = simulate_reference(arm, duration=0.5, prescribed=motion)
    tip_fast, tip_slow = run_ends(arm, fast)[:, -1], run_ends(arm, slow)[:, -1]
    assert np.max(np.linalg.norm(tip_fast - tip_slow, axis=1)) < 1e-6  # m
    assert np.max(np.abs(fast.u - slow.u)) < 1e-4 * np.max(np.abs(slow.u))


def test_energy_gained_is_the_drive_work():
    arm = flexible_link(damping=0.0)
    run = simulate(arm, duration=2.0, prescribed=PrescribedMotion((0,), swing))
    balance = energy_balance(arm, run, disturbances=Disturbances())
    stored = sum(e - e[0] for e in (balance.kinetic, balance.elastic, balance.gravitational))
    work = balance.motor_work
    assert np.max(np.abs(work)) > 1.0  # J
    assert np.max(np.abs(stored - work)) < 1e-3 * np.max(np.abs(work))


def test_an_angle_table_is_a_c2_cubic_spline_through_its_rows():
    t = np.linspace(0.0, 2.0, 41)
    table = AngleTable(t, 0.8 * np.sin(W * t) ** 2)
    knots = t[1:-1]
    for d in (0, 1, 2):
        left = np.array([table(x - 1e-9)[d] for x in knots])
        right = np.array([table(x + 1e-9)[d] for x in knots])
        assert np.max(np.abs(left - right)) < 1e-6  # continuous up to the second derivative
    np.testing.assert_allclose([table(x)[0][0] for x in t], 0.8 * np.sin(W * t) ** 2, atol=1e-15)
    mid = t[:-1] + 0.025
    assert np.max(np.abs([table(x)[0][0] - swing(x)[0][0] for x in mid])) < 1e-4


def test_a_second_motor_can_be_prescribed_while_the_first_is_torque_driven():
    link = LinkParams(segments=4, EI=2.0)
    arm = ArmModel.from_params(ArmParams(links=(link, link)))
    run = simulate(arm, duration=0.5, prescribed=PrescribedMotion((1,), swing), controller=lambda t, q, v: np.array([0.3, 9.0]))
    elbow = run.q[:, arm.motor_v[1]]
    assert np.max(np.abs(elbow - [swing(t)[0][0] for t in run.t])) < 1e-9
    assert np.all(run.u[:, 0] == 0.3)  # the torque-driven motor keeps its command; the driven one records its drive
    assert not np.allclose(run.u[:, 1], 9.0)


@pytest.mark.parametrize(
    "make, word",
    [
        (lambda: AngleTable([0.0, 1.0, 1.0], [0.0, 0.1, 0.2]), "strictly increasing"),
        (lambda: AngleTable([0.0, 1.0], [0.0, np.nan]), "non-finite"),
        (lambda: PrescribedMotion((1, 0), swing), "ascending"),
        (lambda: PrescribedMotion((0,), 3.0), "callable"),
    ],
)
def test_bad_prescribed_motions_are_named(make, word):
    with pytest.raises(ValueError, match=word):
        make()


def test_a_motion_for_a_missing_motor_or_of_the_wrong_size_is_refused():
    arm = flexible_link()
    with pytest.raises(ValueError, match="motor 2 does not exist"):
        simulate(arm, duration=0.01, prescribed=PrescribedMotion((1,), swing))
    two = ArmModel.from_params(ArmParams(links=(LinkParams(segments=3),) * 2))
    with pytest.raises(ValueError, match="2 values each"):
        simulate(two, duration=0.01, prescribed=PrescribedMotion((0, 1), swing))


def _angle_scenario(tmp_path, after_end: str | None):
    from flexarm_pin.config.files import load_scenario

    (tmp_path / "angles.csv").write_text("t,theta_1\n0,0\n0.05,0.02\n0.1,0.03\n")
    extra = "" if after_end is None else f'after_end = "{after_end}"\n'
    (tmp_path / "sc.toml").write_text(
        "[arm]\n[[arm.links]]\nsegments = 4\n[simulation]\nduration = 0.2\noutput_dt = 0.01\n"
        f'[input]\nmotor_angles = "angles.csv"\n{extra}'
    )
    return load_scenario(tmp_path / "sc.toml")


def test_an_angle_table_ending_before_the_run_holds_its_last_angle_only_when_told(tmp_path):
    """after_end = "hold": the motor stays at its last angle, at rest; without it, or with
    "zero" (no motion a drive can make), a table ending early is an error naming both times."""
    from flexarm_pin.config.scenario import run_scenario

    for after_end in (None, "zero"):
        with pytest.raises(ValueError, match=r"covers t = 0 \.\. 0\.1 s, the run needs 0 \.\. 0\.2 s"):
            run_scenario(_angle_scenario(tmp_path, after_end))
    run = run_scenario(_angle_scenario(tmp_path, "hold"))
    motor = run.q[:, 0]
    after = run.t > 0.1 + 1e-9
    table = AngleTable(np.array([0.0, 0.05, 0.1]), np.array([0.0, 0.02, 0.03]))
    before = run.t <= 0.1 + 1e-9
    np.testing.assert_allclose(motor[before], [table(t)[0][0] for t in run.t[before]], atol=1e-12)
    np.testing.assert_allclose(motor[after], 0.03, atol=1e-12)
    np.testing.assert_allclose(run.v[after, 0], 0.0, atol=1e-12)
