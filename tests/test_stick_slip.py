"""Stick-slip is never silent: the count of each motor's repeated rate sign changes, and the warning it gives."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.simulation.accuracy import FAMILY_DEFAULT_ERROR
from flexarm_pin.simulation.watch import STICK_CHANGES, STICK_GAP, STICK_WINDOW, StickSlipCount


def _count(times: list[float], *, kp: float = 0.0, friction: bool = True) -> StickSlipCount:
    """A one-motor count fed a rate that changes sign at each of ``times``, with steps between them, under a
    position gain ``kp`` (N m/rad)."""
    count = StickSlipCount(np.array([0]), [0], friction=friction)
    sign, gains = 1.0, np.array([kp])
    count.accepted(0.0, np.array([sign]), gains)
    for t in times:
        count.accepted(t - 1e-5, np.array([0.0]), gains)  # a zero rate keeps the sign
        sign = -sign
        count.accepted(t, np.array([sign]), gains)
    return count


def test_a_burst_counts_from_its_seventh_change_in_fifty_ms():
    """Six changes within the window count none; a seventh counts all seven; one more in the window counts
    one more; changes spaced wider than the window never count, with position feedback or without."""
    spacing = STICK_WINDOW / STICK_CHANGES  # 7 changes span 6 spacings < the window
    six = [0.1 + k * spacing for k in range(STICK_CHANGES - 1)]
    assert _count(six).count == [0] and _count(six).meta() == {}
    seven = [*six, six[-1] + spacing]
    counted = _count(seven, kp=25.0)
    assert counted.count == [STICK_CHANGES] and counted.span == [[seven[0], seven[-1]]]
    assert _count([*seven, seven[-1] + spacing], kp=25.0).count == [STICK_CHANGES + 1]
    sparse = [0.1 + k * 1.1 * STICK_GAP for k in range(40)]  # 7 changes span more than the window, and no train
    assert _count(sparse).count == [0] and _count(sparse, kp=25.0).count == [0]


def test_without_position_feedback_a_train_counts_from_its_seventh_change():
    """Changes each within STICK_GAP of the last but too sparse for the window: on a motor without position
    feedback a train of seven counts all seven and each further one; a wider gap starts a new train; under
    position feedback (kp > 0) none counts."""
    spacing = 0.9 * STICK_GAP
    assert (STICK_CHANGES - 1) * spacing > STICK_WINDOW  # the window alone would count none
    seven = [0.1 + k * spacing for k in range(STICK_CHANGES)]
    counted = _count(seven)
    assert counted.count == [STICK_CHANGES] and counted.span == [[seven[0], seven[-1]]]
    assert _count([*seven, seven[-1] + spacing]).count == [STICK_CHANGES + 1]
    assert _count(seven, kp=25.0).count == [0]
    gap = seven[-2] + 1.1 * STICK_GAP
    broken = [*seven[:-1], *(gap + spacing * k for k in range(STICK_CHANGES - 1))]  # two trains of six
    assert _count(broken).count == [0]
    meta = counted.meta()["stick_slip"]
    assert meta["open_loop_gap_s"] == STICK_GAP and meta["motors"] == [{"motor": 1, "count": 7, "span_s": counted.span[0]}]


def test_without_friction_sign_changes_are_kept_and_none_is_counted():
    """A motor without friction does not stick: the same burst of sign changes counts none and gives no meta,
    but the run still knows its rates changed sign (the a posteriori check's step cap keys on it)."""
    times = [0.1 + k * STICK_WINDOW / STICK_CHANGES for k in range(3 * STICK_CHANGES)]
    count = _count(times, friction=False)
    assert count.count == [0] and count.meta() == {} and count.changed
    assert _count(times).count == [len(times)]  # with friction, all of them


def test_a_frictionless_motor_driven_back_and_forth_is_not_called_stick_slip():
    """Motor 2 of a 2 x 10 arm driven back and forth at 60 Hz for 0.1 s: with friction its breakaways are
    counted; without friction the run's meta has no ``stick_slip`` and ``flexarm simulate`` warns of none,
    while its check keeps steps of at most 0.1 ms (the rates changed sign)."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import paper_arm
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.simulation.accuracy import stick_slip_warning
    from flexarm_pin.simulation.integrate import simulate

    arm = ArmModel.from_params(paper_arm(segments=10))

    def u(t, q, v):
        return np.array([0.0, 0.3 * np.sin(2 * np.pi * 60.0 * t)])

    kw = dict(duration=0.1, output_dt=0.01, signals=False)
    with_friction = simulate(arm, u, disturbances=Disturbances.paper(), **kw)
    assert with_friction.meta["stick_slip"]["motors"][1]["count"] >= STICK_CHANGES
    assert stick_slip_warning(with_friction) is not None
    without = simulate(arm, u, disturbances=Disturbances(), check=True, **kw)
    assert "stick_slip" not in without.meta and stick_slip_warning(without) is None
    assert without.meta["accuracy_check"]["max_dt"] == 1e-4


def test_a_slower_open_loop_stick_slip_cycle_on_a_smaller_arm_is_warned_of():
    """The family's first motion (0.8 sin 3 pi t, 0.3 sin(2 pi t + 0.5) N m, off at 1.2 s) on 2 x 20 rods:
    motor 2 sticks and slips in a cycle too slow for 7 sign changes within 50 ms, but it has no position
    feedback and its changes come in trains within 25 ms, so the default run counts them and warns; its
    a posteriori estimate confirms the run is more than 1e-4 m off (2.3e-3 m against Radau,
    docs/integrator.md)."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import paper_arm
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.simulation.accuracy import stick_slip_warning
    from flexarm_pin.simulation.integrate import simulate

    arm = ArmModel.from_params(paper_arm(segments=20))
    a, w, phase = np.array([0.8, 0.3]), 2 * np.pi * np.array([1.5, 1.0]), np.array([0.0, 0.5])

    def u(t, q, v):
        return a * np.sin(w * t + phase) if t < 1.2 else np.zeros(2)

    run = simulate(arm, u, duration=1.5, disturbances=Disturbances.paper(), output_dt=0.01, signals=False, check=True)
    motors = {m["motor"]: m for m in run.meta["stick_slip"]["motors"]}
    assert motors[1]["count"] == 0 and motors[2]["count"] >= STICK_CHANGES
    assert "motor 2" in stick_slip_warning(run)
    assert run.meta["accuracy_estimate_m"] > 1e-4


def flexarm(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=cwd, capture_output=True, text=True)


@pytest.fixture
def stick_scenario(tmp_path):
    """The family's first motion (0.8 sin 3 pi t, 0.3 sin(2 pi t + 0.5) N m, friction and cogging) for 0.1 s
    on the paper's 2 x 99 arm, whose motor 2 breaks away every few ms from the start (on 2 x 10 rods none of
    the family's motions breaks away 7 times within 50 ms: docs/integrator.md)."""
    t = np.linspace(0.0, 0.1, 1001)
    u = np.column_stack([0.8 * np.sin(3 * np.pi * t), 0.3 * np.sin(2 * np.pi * t + 0.5)])
    TorqueTable(t, u).to_csv(tmp_path / "tau.csv")
    text = '[input]\ntorque_table = "tau.csv"\n[disturbances]\nfriction = true\ncogging = true\n'
    (tmp_path / "sc.toml").write_text("[simulation]\nduration = 0.1\noutput_dt = 0.01\n" + text)
    (tmp_path / "short.toml").write_text("[simulation]\nduration = 0.03\noutput_dt = 0.01\n" + text)
    (tmp_path / "fine.toml").write_text("[simulation]\nduration = 0.1\noutput_dt = 0.01\ndt = 1e-4\n" + text)
    return tmp_path


def test_simulate_warns_of_stick_slip_at_the_default_and_not_at_the_stick_slip_setting(stick_scenario):
    """At the default settings one warning line names the motor, its breakaways and their time span (as the
    run's meta records them), the error to expect and the setting that removes it; at dt = 1e-4 none."""
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=stick_scenario)
    assert res.returncode == 0, res.stderr
    warnings = [line for line in res.stderr.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 1, res.stderr
    with np.load(stick_scenario / "run.npz") as run:
        meta = json.loads(str(run["meta"]))
    motors = {m["motor"]: m for m in meta["stick_slip"]["motors"]}
    assert motors[1]["count"] == 0 and motors[2]["count"] >= STICK_CHANGES
    t0, t1 = motors[2]["span_s"]
    assert 0.0 < t0 < t1 <= 0.1
    assert f"motor 2 {motors[2]['count']} times between {t0:.3g} and {t1:.3g} s" in warnings[0]
    low, high = FAMILY_DEFAULT_ERROR
    assert "[simulation] dt = 1e-4" in warnings[0] and f"{low:.1e} to {high:.1e} m off" in warnings[0]
    fine = flexarm("simulate", "fine.toml", "-o", "fine.npz", "--quiet", cwd=stick_scenario)
    assert fine.returncode == 0 and "warning:" not in fine.stderr, fine.stderr
    with np.load(stick_scenario / "fine.npz") as run:
        assert json.loads(str(run["meta"]))["stick_slip"]["motors"][1]["count"] >= STICK_CHANGES  # counted, not warned


def _ends_distance(a, b) -> float:
    return float(np.max(np.linalg.norm(a.ends - b.ends, axis=-1)))


def test_the_check_estimates_a_stick_slip_runs_error_within_a_factor_of_three():
    """``simulate(check=True)`` on the family's first motion on 2 x 10 rods (0.6 s, friction and cogging, the
    default settings) records an estimate within a factor of 3 of its true error, against the fast path at
    tol 1e-10 m with steps of at most 0.01 ms (Radau on this motion takes minutes); that reference is checked
    to have converged: at tol 1e-9 m with steps of at most 0.1 ms it moves by under 5 % of the error measured."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import paper_arm
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.simulation.integrate import simulate
    from flexarm_pin.simulation.stepping import Adaptive

    arm = ArmModel.from_params(paper_arm(segments=10))
    a, w, phase = np.array([0.8, 0.3]), 2 * np.pi * np.array([1.5, 1.0]), np.array([0.0, 0.5])

    def u(t, q, v):
        return a * np.sin(w * t + phase)

    kw = dict(duration=0.6, disturbances=Disturbances.paper(), output_dt=0.01, signals=False)
    run = simulate(arm, u, check=True, **kw)
    reference = simulate(arm, u, stepping=Adaptive(tol=1e-10, max_dt=1e-5), **kw)
    looser = simulate(arm, u, stepping=Adaptive(tol=1e-9, max_dt=1e-4), **kw)
    error = _ends_distance(run, reference)
    assert error > 2e-6  # an error well above the reference's level, for the factor to mean something
    assert _ends_distance(looser, reference) < 0.05 * error
    estimate = run.meta["accuracy_estimate_m"]
    assert error / 3 <= estimate <= 3 * error, (estimate, error)
    assert run.meta["accuracy_check"]["tol"] == pytest.approx(run.meta["tol"] / 100)
    assert run.meta["accuracy_check"]["max_dt"] == 1e-4  # the motors' rates changed sign: steps of at most 0.1 ms


def test_simulate_check_records_the_estimate(stick_scenario):
    """``flexarm simulate --check`` records ``accuracy_estimate_m`` in the run's meta and says it on its closing line."""
    res = flexarm("simulate", "short.toml", "-o", "run.npz", "--quiet", "--check", cwd=stick_scenario)
    assert res.returncode == 0, res.stderr
    with np.load(stick_scenario / "run.npz") as run:
        estimate = json.loads(str(run["meta"]))["accuracy_estimate_m"]
    assert 0.0 < estimate < 1e-3
    assert f"accuracy estimate {estimate:.2g} m" in res.stdout


def test_the_fast_path_converges_to_radau_on_a_marginal_stick_slip_motion():
    """Torques just above breakaway on both motors (0.22 N m against tau_S = 0.2 N m), switched off at 1.2 s,
    friction and cogging on, 1.5 s on 2 x 10 rods: Radau at rtol 1e-7 and 1e-8 agree within 1e-6 m (the
    motion is well-conditioned), and the fast path converges to it: its error falls from the default to
    steps of at most 0.1 ms to tol 1e-9 with them, the last within 1e-5 m; the default's a posteriori
    estimate is within a factor of 3 of its error against Radau."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.params import paper_arm
    from flexarm_pin.model.torques import Disturbances
    from flexarm_pin.simulation.integrate import simulate
    from flexarm_pin.simulation.reference import simulate_reference
    from flexarm_pin.simulation.stepping import Adaptive

    arm = ArmModel.from_params(paper_arm(segments=10))
    a, w, phase = np.array([0.22, 0.22]), 2 * np.pi * np.array([1.0, 1.0]), np.array([0.0, 0.5])
    off = np.zeros(2)

    def u(t, q, v):
        return off if t >= 1.2 else a * np.sin(w * t + phase)

    kw = dict(duration=1.5, disturbances=Disturbances.paper(), output_dt=0.01)
    loose = simulate_reference(arm, u, rtol=1e-7, atol=1e-7, **kw)
    radau = simulate_reference(arm, u, rtol=1e-8, atol=1e-8, **kw)
    assert _ends_distance(loose, radau) < 1e-6
    run = simulate(arm, u, check=True, signals=False, **kw)
    errors = [_ends_distance(run, radau)]
    for stepping in (Adaptive(max_dt=1e-4), Adaptive(tol=1e-9, max_dt=1e-4)):
        errors.append(_ends_distance(simulate(arm, u, stepping=stepping, signals=False, **kw), radau))
    assert errors[0] > errors[1] > errors[2], errors
    assert errors[2] < 1e-5, errors
    estimate = run.meta["accuracy_estimate_m"]
    assert errors[0] / 3 <= estimate <= 3 * errors[0], (estimate, errors[0])
