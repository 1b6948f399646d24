"""Feedback the integrator sees without being told: finite-difference gains of a plain callable, and stalls.

A controller that declares no ``feedback_gains`` gets its diagonal motor feedback estimated
by finite differences (``control.FiniteDifferenceGains``), so that a plain-callable PD runs
like the declared one; feedback no estimate can see stops with a diagnosis, not a hang.
"""

from __future__ import annotations

import signal
from contextlib import contextmanager

import numpy as np
import pytest

from flexarm_pin.control.controllers import JointPD, JointReference, TorqueTable
from flexarm_pin.control.trajectories import joint_desired, linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.feedback import ControllerSum, FiniteDifferenceGains, with_feedback_gains
from flexarm_pin.simulation.integrate import SimulationStalled, simulate

KP, KD = (25.0, 22.0), (4.2, 2.2)  # the paper's plain-PD baseline


@contextmanager
def fails_after(seconds: int):
    """Turn a hang into a failure after ``seconds`` of wall time (a guard, not a speed measurement)."""

    def expire(signum, frame):
        raise TimeoutError(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)


@pytest.fixture(scope="module")
def arm():
    return ArmModel.from_params(paper_arm(segments=10))


@pytest.fixture(scope="module")
def baseline(arm):
    t = np.arange(1501) * 1e-3
    theta, dtheta, _ = joint_desired(linear_path(0.5, 0.5), t)
    return JointPD(JointReference(t, theta, dtheta), arm.motor_v, kp=KP, kd=KD)


def test_finite_differences_recover_the_gains_of_a_pd(arm, baseline):
    rng = np.random.default_rng(3)
    plain = FiniteDifferenceGains(lambda t, q, v: baseline(t, q, v), arm.motor_v)
    q, v = rng.normal(size=arm.nv), rng.normal(size=arm.nv)
    np.testing.assert_array_equal(plain(0.3, q, v), baseline(0.3, q, v))  # the output is the controller's
    motor_v, kp, kd = plain.feedback_gains()
    np.testing.assert_array_equal(motor_v, arm.motor_v)
    np.testing.assert_allclose(kp, KP, rtol=1e-6)
    np.testing.assert_allclose(kd, KD, rtol=1e-6)
    assert plain.gains_version == 1


def test_estimate_is_refreshed_and_keeps_only_negative_feedback(arm):
    k = [1.0]
    # u_1 = -k theta_1 (a spring whose stiffness changes), u_2 = +5 theta_2 (positive feedback: clipped)
    plain = FiniteDifferenceGains(
        lambda t, q, v: np.array([-k[0] * q[arm.motor_v[0]], 5.0 * q[arm.motor_v[1]]]), arm.motor_v, refresh=3
    )
    q, v = np.zeros(arm.nv), np.zeros(arm.nv)
    plain(0.0, q, v)
    np.testing.assert_allclose(plain.kp, [1.0, 0.0], rtol=1e-6)
    k[0] = 7.0
    plain(0.0, q, v), plain(0.0, q, v)
    np.testing.assert_allclose(plain.kp, [1.0, 0.0], rtol=1e-6)  # not yet: every third call
    plain(0.0, q, v)
    np.testing.assert_allclose(plain.kp, [7.0, 0.0], rtol=1e-6)
    assert plain.gains_version == 2


def test_declared_parts_are_kept_and_plain_parts_wrapped(arm, baseline):
    table = TorqueTable([0.0, 1.0], [[1.0, 0.0], [1.0, 0.0]])
    assert with_feedback_gains(baseline, arm.motor_v) is baseline
    assert with_feedback_gains(table, arm.motor_v) is table
    total = with_feedback_gains(ControllerSum((table, baseline, lambda t, q, v: -3.0 * v[arm.motor_v])), arm.motor_v)
    assert total.parts[:2] == (table, baseline) and isinstance(total.parts[2], FiniteDifferenceGains)
    total(0.0, np.zeros(arm.nv), np.zeros(arm.nv))
    _, kp, kd = total.feedback_gains()
    np.testing.assert_allclose(kp, KP, rtol=1e-6)
    np.testing.assert_allclose(kd, np.array(KD) + 3.0, rtol=1e-6)
    assert total.gains_version == 1


def test_plain_callable_pd_follows_the_declared_one(arm, baseline):
    """The plain-PD baseline with friction and cogging, 1.5 s at default settings, both ways."""
    declared = simulate(arm, duration=1.5, controller=baseline, disturbances=Disturbances.paper())
    plain = simulate(arm, duration=1.5, controller=lambda t, q, v: baseline(t, q, v), disturbances=Disturbances.paper())
    gap = np.linalg.norm(arm.ends_trajectory(declared.q) - arm.ends_trajectory(plain.q), axis=-1)
    assert np.max(gap) < 1e-5  # m
    assert plain.n_steps < 1.1 * declared.n_steps


def test_feedback_no_estimate_sees_stops_with_a_diagnosis(arm):
    """Stiff rate feedback on the pseudo-joint before the elbow: explicit, so the steps collapse."""
    pseudo = arm.motor_v[1] - 1
    with fails_after(30), pytest.raises(SimulationStalled) as info:
        simulate(arm, duration=1.5, controller=lambda t, q, v: np.array([1.0, -100.0 * v[pseudo]]))
    message = str(info.value)
    assert len(message.splitlines()) == 1
    assert "far below the largest step" in message and "feedback_gains()" in message
    partial = info.value.result
    assert partial.status == "stalled" and len(partial.t) >= 1 and np.all(np.isfinite(partial.q))


def test_unstable_controller_stops_with_a_diagnosis(arm):
    """Positive feedback on both motors (the estimate clips it, so it stays explicit)."""
    unstable = lambda t, q, v: 100.0 * q[arm.motor_v] + 0.1  # noqa: E731
    with fails_after(30), pytest.raises(SimulationStalled, match="lower its gains"):
        simulate(arm, duration=1.5, controller=unstable)


def test_a_run_that_stops_advancing_stops_with_a_diagnosis(arm, monkeypatch):
    """A controller so slow that the run advances less than one largest step per window of wall time."""
    import time

    from flexarm_pin.simulation import watch

    monkeypatch.setattr(watch, "STALL_WALL_S", 0.3)

    def slow(t, q, v):
        time.sleep(0.05)
        return np.zeros(2)

    with fails_after(30), pytest.raises(SimulationStalled, match=r"s simulated in the last \d+\.\d s of wall time; "):
        simulate(arm, duration=1.5, controller=ExplicitOnly(slow))  # no finite differences multiply its cost


class ExplicitOnly:
    """A controller that declares it has no feedback for the implicit step."""

    def __init__(self, controller):
        self.controller = controller

    def __call__(self, t, q, v):
        return self.controller(t, q, v)

    def feedback_gains(self):
        return None


def test_benchmark_runs_on_a_small_arm():
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "plain_callable_pd.py"
    res = subprocess.run([sys.executable, str(script), "--segments", "4"], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "wall ratio plain / declared" in res.stdout and "stiff pseudo-joint feedback: stopped after" in res.stdout


def test_a_large_largest_step_makes_no_ordinary_run_a_stall(arm):
    """The stall limits are absolute (at most STALL_MEAN_STEP, MIN_STEP): with max_dt = the duration, a
    tight tolerance's 2784 steps of about 0.5 ms are no stall, as they were when the limit was 1e-3 of max_dt."""
    from flexarm_pin.simulation import watch
    from flexarm_pin.simulation.stepping import Adaptive
    from flexarm_pin.validation import paper_linear_torques

    table, _ = paper_linear_torques(arm)
    kw = dict(duration=1.5, disturbances=Disturbances.paper(), stepping=Adaptive(tol=1e-7, max_dt=1.5))
    run = simulate(arm, table, **kw)
    assert run.status == "ok" and run.n_steps > watch.STALL_STEPS
    relative = watch.StallWatch(1.5)
    relative.mean_limit = watch.STALL_FRACTION * 1.5  # the limit as a fraction of max_dt alone
    with pytest.raises(SimulationStalled, match=r"far below the largest step 1\.5 s"):
        for t1, h in zip(run.step_times[1:], np.diff(run.step_times), strict=True):
            relative.accepted(t1, h)


def test_the_smallest_step_is_absolute():
    from flexarm_pin.simulation.watch import StallWatch

    for dt in (1.0, 1e-3, 1e-6):
        watch = StallWatch(dt)
        watch.rejected(0.1, 2e-10)  # above MIN_STEP whatever dt
        with pytest.raises(SimulationStalled, match=r"^simulation stalled at t = 0\.1 s: the step fell below 1e-10 s "):
            watch.rejected(0.1, 5e-11)


@pytest.mark.parametrize(
    "make, state, cause",
    [
        (lambda arm: lambda t, q, v: np.array([0.0, -100.0 * v[arm.motor_v[1] - 1]]), "rest", "pseudo-joint link1_joint9"),
        (lambda arm: lambda t, q, v: np.array([-50.0 * q[arm.motor_v[1]], 0.0]), "rest", "feeds back the angle of link2_motor"),
        (lambda arm: lambda t, q, v: 100.0 * q[arm.motor_v], "rest", "positive feedback on motor"),
        (lambda arm: lambda t, q, v: np.array([1.0 if t > 0.2 else 0.0, 0.0]), "rest", "the input of motor 1 jumps by 1 N m"),
        (lambda arm: lambda t, q, v: np.array([1.0, 0.0]), "runaway", "the arm runs away (link1_joint2 at 2e+03 rad/s)"),
        (lambda arm: lambda t, q, v: np.array([np.sin(t), 0.0]), "rest", "the state shows no explicit feedback, jump or runaway"),
        (lambda arm: lambda t, q, v: np.array([0.0, 5.0]), "start", "the input of motor 2 starts at 5 N m at t = 0"),
        (
            lambda arm: JointPD(JointReference(np.array([0.0, 1.0]), *np.zeros((2, 2, 2))), arm.motor_v, kp=KP, kd=KD),
            "rest",
            "the state shows no",  # a declared PD is implicit: no cause
        ),
    ],
)
def test_a_stall_names_the_likeliest_cause_from_the_state(arm, make, state, cause):
    from flexarm_pin.simulation.feedback import with_feedback_gains
    from flexarm_pin.simulation.watch import stall_cause

    y = np.zeros(2 * arm.nv + arm.n_motors)
    if state == "runaway":
        y[arm.nv + 2] = 2e3  # rad/s, the rate of link1_joint2
    controller = with_feedback_gains(make(arm), arm.motor_v)  # as simulate wraps it
    message = stall_cause(arm, controller, 0.0 if state == "start" else 0.2 - 1e-8, y, np.zeros(arm.nv))
    assert cause in message and len(message.splitlines()) == 1, message
