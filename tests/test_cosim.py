"""``simulation.cosim``: the arm as a co-simulation unit, without an FMI layer (tests/test_fmu.py runs it
as an FMU): the motion between communication points, the integrator continued where the inputs
hold, restarted where a torque jumps, and why."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.config.files import with_segments
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.control.rigid import RigidFeedforward
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.report.fmu import held_torque_table
from flexarm_pin.simulation.cosim import ArmCosimulation, ExtrapolatedAngles, output_names
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepper import INITIAL_DT, MAX_GROWTH
from flexarm_pin.simulation.stepping import DEFAULT_DT, Adaptive, Fixed

H = 1e-3  # s, communication step


@pytest.fixture(scope="module")
def arm_2x20():
    return ArmModel.from_params(with_segments(ArmParams(), segments=[20]))


def run_cosim(arm, t, tau, **kw):
    """Tip (K, 2), m, of the co-simulation driven by tau (K, N) set at the points t (K,), and the unit."""
    co = ArmCosimulation(arm, **kw)
    co.start(t[0], tau[0])
    tips = [[co.outputs()["tip_x"], co.outputs()["tip_y"]]]
    for k in range(len(t) - 1):
        co.step(t[k], t[k + 1] - t[k], tau[k])
        tips.append([co.outputs()["tip_x"], co.outputs()["tip_y"]])
    return np.array(tips), co


def test_extrapolated_angles_follow_a_cubic_exactly_once_four_points_are_in():
    """The motion between communication points is the cubic through the last four: on a cubic theta(t)
    its angle, rate and acceleration are exact (to rounding) at any time of the next step; before four
    points it is the polynomial through those given (a constant at the first)."""
    c = np.array([[0.3, -0.2], [1.1, 0.4], [-2.0, 0.7], [0.9, -1.3]])  # theta = c0 + c1 t + c2 t^2 + c3 t^3, two motors

    def exact(t):
        return (
            c[0] + c[1] * t + c[2] * t**2 + c[3] * t**3,
            c[1] + 2 * c[2] * t + 3 * c[3] * t**2,
            2 * c[2] + 6 * c[3] * t,
        )

    motion = ExtrapolatedAngles(2)
    times = [0.0, 0.001, 0.0025, 0.0035, 0.0045]  # a variable communication step
    motion.add(times[0], exact(times[0])[0])
    theta, dtheta, ddtheta = motion(0.0007)
    np.testing.assert_array_equal(theta, exact(0.0)[0])
    assert not np.any(dtheta) and not np.any(ddtheta)
    for tk in times[1:]:
        motion.add(tk, exact(tk)[0])
    for t in (0.0045, 0.005, 0.0055):
        for got, want in zip(motion(t), exact(t), strict=True):
            np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)
    motion.add(0.0045, exact(0.0045)[0] + 1.0)  # a second value at the last time replaces the first
    assert len(motion.t) == 4 and motion(0.0045)[0] == pytest.approx(exact(0.0045)[0] + 1.0)


@pytest.mark.slow  # 2-3 s: a reference of 9600 steps
def test_adaptive_steps_restarted_where_torques_jump_follow_the_exact_hold(arm_2x20):
    """The paper's rigid torques held over 1 ms steps for 0.3 s, friction and cogging on, default tol:
    restarting the stepper's history where a torque changed puts the tip more than 5 times closer to
    the exact solution of the hold (fixed steps of 1/32 ms, which end on every point) than continuing
    across the jumps, whose error the step control does not see (15 times measured; docs/fmu.md)."""
    t = np.arange(301) * H
    tau = np.array([RigidFeedforward(arm_2x20, linear_path.for_arm(arm_2x20), sample_dt=H)(tk, None, None) for tk in t])
    dist = Disturbances.paper()
    exact = simulate(arm_2x20, held_torque_table(t, tau), duration=0.3, disturbances=dist, stepping=Fixed(H / 32), output_dt=H)
    restarted, co = run_cosim(arm_2x20, t, tau, disturbances=dist)
    continued, co_continued = run_cosim(arm_2x20, t, tau, disturbances=dist, restart_at_jumps=False)
    assert co.restarts == np.count_nonzero(np.any(np.diff(tau[:-1], axis=0) != 0, axis=1)) and co_continued.restarts == 0
    error_restarted = np.max(np.abs(restarted - exact.ends[:, -1]))
    error_continued = np.max(np.abs(continued - exact.ends[:, -1]))
    assert error_restarted < error_continued / 5


def test_adaptive_steps_continue_across_points_where_the_inputs_hold(arm_2x20):
    """Constant torques, 500 communication steps of 1 ms, friction and cogging: no restart, and fewer steps
    than a restart at every point would need just to grow from INITIAL_DT back to 1 ms (each step at
    most MAX_GROWTH times the last); the tip within twice the error of ``simulate`` of the same torques
    (whose steps do not stop at the points) from a run at tol 1e-10 m (1.2 times measured)."""
    t = np.arange(501) * H
    u = np.array([0.3, -0.1])
    dist = Disturbances.paper()
    tips, co = run_cosim(arm_2x20, t, np.tile(u, (len(t), 1)), disturbances=dist)
    table = TorqueTable(t[[0, -1]], np.array([u, u]))
    run = simulate(arm_2x20, table, duration=0.5, disturbances=dist, output_dt=H)
    tight = simulate(arm_2x20, table, duration=0.5, disturbances=dist, output_dt=H, stepping=Adaptive(tol=1e-10))
    growth_steps = int(np.ceil(np.log(DEFAULT_DT / INITIAL_DT) / np.log(MAX_GROWTH)))  # 7
    assert co.restarts == 0 and co.n_steps < growth_steps * (len(t) - 1)
    assert co.integrator["order"] == 3 and co.stepper.current_order == 3
    error = np.max(np.abs(tips - tight.ends[:, -1]))
    assert error <= 2 * np.max(np.abs(run.ends[:, -1] - tight.ends[:, -1]))


def test_fixed_steps_are_the_steps_of_simulate(arm_2x20):
    """Fixed steps of 0.5 ms under 1 ms points: two per point, every step of ``simulate`` of the held table."""
    t = np.arange(101) * H
    rng = np.random.default_rng(3)
    tau = np.cumsum(rng.normal(scale=0.05, size=(len(t), 2)), axis=0)
    tips, co = run_cosim(arm_2x20, t, tau, stepping=Fixed(H / 2))
    run = simulate(arm_2x20, held_torque_table(t, tau), duration=0.1, stepping=Fixed(H / 2), output_dt=H)
    assert co.n_steps == run.n_steps == 200
    assert np.max(np.abs(tips - run.ends[:, -1])) < 1e-12  # m


def test_outputs_and_bad_steps(arm_2x20):
    names = output_names(arm_2x20, "motor_angles")
    assert names[:2] == ["omega_1", "omega_2"] and "theta_1" not in names and names[-2:] == ["tip_x", "tip_y"]
    co = ArmCosimulation(arm_2x20, stepping=Adaptive())
    with pytest.raises(ValueError, match="not started"):
        co.step(0.0, H, [0.0, 0.0])
    co.start(0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="expected 2 values"):
        co.step(0.0, H, [0.0])
    with pytest.raises(ValueError, match="but the arm is at t = 0"):
        co.step(0.5, H, [0.0, 0.0])
    with pytest.raises(ValueError, match="inputs must be one of"):
        ArmCosimulation(arm_2x20, inputs="angles")


def test_angle_inputs_converge_to_the_spline_of_the_same_motion_at_second_order(tmp_path):
    """A one-link arm under gravity whose motor follows a quintic smoothstep from rest (0 to 0.6 rad in
    0.5 s), set at the communication points: the root moment approaches that of ``simulate`` with the
    motion's C2 spline (tabulated every 0.1 ms) at second order in the communication step, the order of
    the cubic extrapolation's acceleration (same fixed steps, H / 2, in both: only the motion differs).
    Measured: 2.5e-3, 6.2e-4 of the peak at 2 and 1 ms."""
    from flexarm_pin.config.files import read_arm_file
    from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion

    (tmp_path / "arm.toml").write_text("gravity = [0.0, -9.81]\n[[links]]\nsegments = 20\n")
    arm = ArmModel.from_params(read_arm_file(tmp_path / "arm.toml").arm)
    duration = 0.5

    def theta(t):
        s = np.minimum(t, duration) / duration
        return 0.6 * s**3 * (10 - 15 * s + 6 * s**2)

    samples = np.arange(5001) * 1e-4
    motion = PrescribedMotion((0,), AngleTable(samples, theta(samples)[:, None]))
    errors = []
    for h in (2e-3, 1e-3):
        t = np.arange(round(duration / h) + 1) * h
        run = simulate(arm, None, duration=duration, prescribed=motion, stepping=Fixed(h / 2), output_dt=h)
        co = ArmCosimulation(arm, inputs="motor_angles", stepping=Fixed(h / 2))
        co.start(0.0, [theta(0.0)])
        moment = [co.outputs()["root_moment_1"]]
        for k in range(len(t) - 1):
            co.step(t[k], t[k + 1] - t[k], [theta(t[k])])
            moment.append(co.outputs()["root_moment_1"])
        errors.append(np.max(np.abs(np.array(moment) - run.root_moment[:, 0])) / np.max(np.abs(run.root_moment[:, 0])))
    assert errors[1] < 1e-3 and errors[0] / errors[1] > 3.5
