"""The fast IMEX-BDF stepper against the slow, obvious reference (scipy Radau on plain ABA)."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import elastic_energy, forward_dynamics, kinetic_energy
from flexarm_pin.model.modes import natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams, paper_arm
from flexarm_pin.model.torques import CoggingParams, Disturbances, FrictionParams
from flexarm_pin.simulation.integrate import (
    SimulationDiverged,
    SimulationInterrupted,
    SimulationStalled,
    default_order,
    simulate,
)
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepper import ImexBdf
from flexarm_pin.simulation.stepping import Adaptive, Fixed


def smooth_torque(t, q=None, v=None):
    """A smooth bang-bang-like motor torque over 0.8 s (N m), zero after."""
    s = np.sin(np.pi * np.clip(t / 0.8, 0.0, 1.0))
    return np.array([6.0 * s * np.cos(np.pi * t / 0.8), 1.5 * s])


@pytest.fixture(scope="module")
def small_arm() -> ArmModel:
    return ArmModel.from_params(paper_arm(segments=6))


@pytest.fixture(scope="module")
def reference(small_arm):
    """Radau at rtol 1e-10, friction and cogging on."""
    return simulate_reference(
        small_arm, duration=1.2, controller=smooth_torque, disturbances=Disturbances.paper(), output_dt=0.01
    )


def test_one_tiny_step_gives_the_plain_dynamics(small_arm):
    """(v1 - v0)/h -> a of dynamics.forward_dynamics as h -> 0: the compiled kernels compute the same plant."""
    rng = np.random.default_rng(1)
    q, v, z = rng.normal(0, 0.3, small_arm.nv), rng.normal(0, 1, small_arm.nv), rng.normal(0, 0.05, 2)
    dist = Disturbances.paper()
    u = np.array([0.7, -0.3])
    a = forward_dynamics(small_arm, q, v, u, z, dist)
    stepper = ImexBdf(small_arm, dist, 1)
    stepper.reset(0.0, q, v, z)
    deviations = []
    for h in (1e-9, 1e-10):  # well below 1/|lambda| of the stiffest mode (~1e-7 s here)
        y1, _ = stepper.attempt(h, lambda t, q, v: u)
        deviations.append(np.max(np.abs((y1[small_arm.nv : 2 * small_arm.nv] - v) / h - a)) / np.max(np.abs(a)))
    assert deviations[0] < 2e-3 and deviations[1] < deviations[0] / 5  # O(h): the implicit step's a1 = a(y1)


def test_fast_path_matches_radau_with_friction_and_cogging(small_arm, reference):
    fast = simulate(small_arm, duration=1.2, controller=smooth_torque, disturbances=Disturbances.paper(), output_dt=0.01)
    e_ref = small_arm.ends_trajectory(reference.q)
    e_fast = small_arm.ends_trajectory(fast.q)
    assert np.max(np.abs(e_fast - e_ref)) < 1e-4  # m, the accuracy the default tolerance is chosen for
    assert np.max(np.abs(fast.z - reference.z)) < 5e-3  # N m, friction states
    np.testing.assert_allclose(fast.u, reference.u, atol=1e-12)  # the same commanded torques


def smooth_start_torque(t, q=None, v=None):
    """smooth_torque with a start flat to second order: the lower-order start-up steps then stay in the order."""
    return smooth_torque(t) * np.clip(t / 0.8, 0.0, 1.0) ** 2


@pytest.mark.parametrize("order", [1, 2, 3])
def test_observed_order_of_convergence(order):
    """Fixed steps halved: the error against a tight reference shrinks by 2^order."""
    arm = ArmModel.from_params(paper_arm(segments=4))
    duration = 0.6
    ref = simulate_reference(arm, duration=duration, controller=smooth_start_torque, output_dt=0.02, rtol=1e-11, atol=1e-11)
    e_ref = arm.ends_trajectory(ref.q)
    errors = []
    for dt in (2e-3, 1e-3, 5e-4):
        run = simulate(arm, duration=duration, controller=smooth_start_torque, output_dt=0.02, stepping=Fixed(dt, order))
        errors.append(np.max(np.abs(arm.ends_trajectory(run.q) - e_ref)))
    observed = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(observed - order) < 0.35), (errors, observed)


def test_adaptive_error_shrinks_with_the_tolerance(small_arm):
    dist = Disturbances(cogging=CoggingParams())
    ref = simulate_reference(small_arm, duration=1.2, controller=smooth_torque, disturbances=dist, output_dt=0.01)
    e_ref = small_arm.ends_trajectory(ref.q)
    errors, steps = [], []
    for tol in (1e-5, 1e-7):
        run = simulate(
            small_arm, duration=1.2, controller=smooth_torque, disturbances=dist, output_dt=0.01, stepping=Adaptive(tol, 0.01)
        )
        errors.append(np.max(np.abs(run.ends - e_ref)))
        steps.append(run.n_steps)
    assert errors[1] < errors[0] / 5 and steps[1] > steps[0]


def test_energy_of_a_free_vibration_is_kept():
    """Paper arm, no damping, friction, cogging or input, released from a bent shape at rest:
    total energy within 0.1 % over 1.5 s.  The shape is the second free mode (motors free), about
    1 cm at the tip; BDF2 (the order for undamped arms) dissipates as (omega h)^4 per step, hence dt."""
    arm = ArmModel.from_params(paper_arm(damping=0.0))
    shape = natural_modes(arm, count=2, motors="free").shapes[:, 1]
    q0 = 0.004 * shape / np.max(np.abs(shape))
    run = simulate(arm, duration=1.5, q0=q0, output_dt=0.05, stepping=Adaptive(max_dt=5e-4))
    assert run.meta["method"] == "imex-bdf2"  # undamped: the L-stable order
    data = arm.create_data()
    energy = np.array([kinetic_energy(arm, q, v, data) for q, v in zip(run.q, run.v, strict=True)]) + elastic_energy(arm, run.q)
    assert np.linalg.norm(arm.ends(q0)[-1] - [1.0, 0.0]) > 5e-3
    assert np.max(np.abs(energy / energy[0] - 1.0)) < 1e-3


def test_default_order_follows_the_damping():
    assert default_order(ArmModel.from_params(paper_arm(segments=3))) == 3
    assert default_order(ArmModel.from_params(paper_arm(segments=3)), adaptive=False) == 2
    assert default_order(ArmModel.from_params(paper_arm(segments=3, damping=0.0))) == 2


def test_divergence_stops_with_the_time(small_arm):
    # the steps collapse within microseconds (a stall, a kind of divergence), naming the time and a torque far too large
    with pytest.raises(SimulationDiverged, match=r"stalled at t = \d\.\d+e-06 s: .*the arm runs away .*a torque far too large"):
        simulate(small_arm, duration=1.0, controller=lambda t, q, v: np.array([1e12, 0.0]), output_dt=0.01)
    with pytest.raises(SimulationDiverged, match=r"diverged at t = ") as info:  # fixed steps cannot shrink: the rates run away
        simulate(small_arm, duration=1.0, controller=lambda t, q, v: np.array([1e12, 0.0]), stepping=Fixed(1e-3), output_dt=0.01)
    partial = info.value.result  # the samples before the divergence, finite, said so
    assert partial.status == "diverged" and partial.meta["diagnosis"] == str(info.value)
    assert partial.t[-1] < info.value.t and all(np.all(np.isfinite(x)) for x in (partial.q, partial.v, partial.u, partial.a))


def test_interrupt_keeps_what_was_computed(small_arm):
    def interrupting(t, q, v):
        if t > 0.3:
            raise KeyboardInterrupt
        return smooth_torque(t)

    with pytest.raises(SimulationInterrupted) as info:
        simulate(small_arm, duration=1.0, controller=interrupting, output_dt=0.01)
    assert isinstance(info.value, KeyboardInterrupt)  # every handler of Ctrl-C catches it
    run = info.value.result
    assert run.status == "interrupted" and run.t[-1] <= info.value.t <= 0.3 + 1e-3
    assert 0.25 <= run.t[-1] <= 0.3 and len(run.t) == len(run.q) == len(run.u)
    assert np.all(np.isfinite(run.q))


def test_torque_table_input_and_samples(small_arm):
    t = np.linspace(0.0, 1.0, 101)
    table = TorqueTable(t, np.array([smooth_torque(x) for x in t]))
    run = simulate(small_arm, duration=1.5, controller=table, output_dt=0.005)
    np.testing.assert_allclose(run.t, np.arange(301) * 0.005, atol=1e-12)
    assert run.q.shape == (301, small_arm.nv) and run.u.shape == (301, 2)
    np.testing.assert_array_equal(run.u[run.t > 1.0], 0.0)  # zero outside the table


def test_single_link_with_everything_optional_off():
    """One link, no hub mass, no payload: the fast path follows Radau on the plain dynamics."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=5, hub_mass=0.0),), payload=PayloadParams(0, 0)))

    def push(t, q, v):
        return np.array([0.01])  # N m

    run = simulate(arm, push, duration=0.2, output_dt=0.01)
    ref = simulate_reference(arm, push, duration=0.2, output_dt=0.01)
    assert run.q.shape == (21, 5)
    assert np.max(np.abs(run.tip - ref.tip)) < 1e-5 * np.max(np.abs(ref.tip[:, 1]))
    assert np.max(np.abs(ref.tip[:, 1])) > 5e-4  # m: the tip does move (0.74 mm)


def test_both_paths_return_one_result_type(small_arm, reference):
    """Fast and reference runs carry the same fields with the same meaning."""
    fast = simulate(small_arm, smooth_torque, duration=1.2, disturbances=Disturbances.paper(), output_dt=0.01)
    for run in (fast, reference):
        assert type(run).__name__ == "RunResult" and run.status == "ok"
        assert run.reach == pytest.approx(1.0, rel=1e-15)  # the paper arm's l1 + l2
        np.testing.assert_allclose(run.ends, small_arm.ends_trajectory(run.q), rtol=0, atol=0)
    # n_steps counts accepted steps on both paths; Radau spends several evaluations per step
    assert fast.n_steps == len(fast.step_times) > 10
    assert 10 < reference.n_steps < reference.meta["nfev"]


def test_bad_arguments(small_arm):
    for kw, word in (
        ({"duration": -1.0}, "duration"),
        ({"duration": 1.0, "output_dt": 0.0}, "output_dt"),
        ({"duration": 1.0, "q0": np.zeros(3)}, "q0"),
        ({"duration": 1.0, "stepping": 1e-3}, "stepping"),
    ):
        with pytest.raises(ValueError, match=word):
            simulate(small_arm, **kw)
    for make, word in (
        (lambda: Adaptive(tol=float("nan")), "Adaptive.tol"),
        (lambda: Adaptive(max_dt=0.0), "Adaptive.max_dt"),
        (lambda: Fixed(1e-3, order=4), "Fixed.order"),
        (lambda: Fixed(-1e-3), "Fixed.dt"),
    ):
        with pytest.raises(ValueError, match=word):
            make()


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"stepping": Adaptive(max_dt=5.0)}, r"^Adaptive\.max_dt = 5 s exceeds duration = 1 s$"),
        ({"stepping": Fixed(2.0), "output_dt": 0.5}, r"^Fixed\.dt = 2 s exceeds duration = 1 s$"),
        ({"output_dt": 2.0}, r"^output_dt = 2 s exceeds duration = 1 s"),
        ({"stepping": Adaptive(tol=2.0)}, r"^Adaptive\.tol = 2 m exceeds the arm's reach 1 m"),
        ({"duration": 2e4}, r"^duration = 20000 s at output_dt = 0\.001 s gives 2e\+07 samples"),
        ({"duration": float("inf")}, r"^duration must be a positive finite number"),
    ],
)
def test_settings_that_do_not_fit_together_are_refused_before_the_run(small_arm, kw, message):
    with pytest.raises(ValueError, match=message):
        simulate(small_arm, **{"duration": 1.0, **kw})
    with pytest.raises(ValueError, match=r"^Fixed\.dt = 1e-12 s is below the smallest step the integrator takes, 1e-10 s$"):
        Fixed(1e-12)


def test_a_run_too_large_for_memory_is_refused_by_its_bytes():
    """1000 s at 1 ms is 1e6 samples, within MAX_SAMPLES, but 4.5 GiB on the paper's 2 x 99 arm."""
    arm = ArmModel.from_params(paper_arm())
    too_large = r"^duration = 1000 s at output_dt = 0\.001 s gives 1e\+06 samples of 4792 bytes, 4\.46 GiB"
    with pytest.raises(ValueError, match=too_large):
        simulate(arm, duration=1000.0)


def test_fixed_steps_longer_than_the_sampling_shrink_to_it_in_python(small_arm):
    """The Python API keeps the documented shrinking (the paper's fast tests rely on it); a scenario refuses it."""
    coarse = simulate(small_arm, smooth_torque, duration=0.1, output_dt=0.01, stepping=Fixed(0.02))
    fine = simulate(small_arm, smooth_torque, duration=0.1, output_dt=0.01, stepping=Fixed(0.01))
    assert coarse.n_steps == fine.n_steps == 10
    np.testing.assert_array_equal(coarse.q, fine.q)


def test_friction_and_cogging_params_validated():
    with pytest.raises(ValueError, match=r"friction\.stiffness"):
        FrictionParams(stiffness=-1.0)
    with pytest.raises(ValueError, match=r"cogging\.poles"):
        CoggingParams(poles=0)


def test_divergence_error_pickles():
    import pickle

    e = pickle.loads(pickle.dumps(SimulationDiverged(0.25, "non-finite state")))
    assert isinstance(e, SimulationDiverged) and e.t == 0.25 and "t = 0.25 s" in str(e)
    assert e.reason == "non-finite state" and e.result is None
    s = pickle.loads(pickle.dumps(SimulationStalled(0.5, "crawls", result="a run")))  # the run stays behind
    assert type(s) is SimulationStalled and isinstance(s, SimulationDiverged) and s.result is None
    assert str(s) == "simulation stalled at t = 0.5 s: crawls" and s.reason == "crawls"
    i = pickle.loads(pickle.dumps(SimulationInterrupted(0.75)))
    assert type(i) is SimulationInterrupted and i.t == 0.75 and str(i) == "simulation interrupted at t = 0.75 s"


def test_the_first_step_is_error_controlled(small_arm):
    """With only the initial state in the history, the first step's error estimate compares implicit
    with explicit Euler from the initial derivative: non-zero, and O(h^2) like BDF1's local error."""
    dist = Disturbances.paper()
    u = np.array([0.5, 0.3])  # a torque that is on from t = 0

    def first_error(h):
        stepper = ImexBdf(small_arm, dist, 3)
        stepper.reset(0.0, small_arm.neutral(), np.zeros(small_arm.nv), np.zeros(2))
        stepper.attempt(h, lambda t, q, v: u)
        return stepper.last_error

    e1, e2 = first_error(2e-8), first_error(1e-8)  # below the stiffest time constant (~1e-7 s on 2 x 6)
    assert e1 > 0.0
    assert 3.5 < e1 / e2 < 4.5


@pytest.mark.slow
def test_a_torque_on_from_the_start_moves_the_elbow_as_radau_does():
    """Paper arm (2 x 99): seeded random constant motor torques from t = 0 push link 1's light last rod
    (1e-7 kg m^2 about the elbow) and motor 2's friction state through a transient of microseconds,
    which the friction state remembers; 2 ms later motor 2's angle is within tol / (its 0.5 m lever)
    of Radau, the tip within tol."""
    arm = ArmModel.from_params(paper_arm())
    rng = np.random.default_rng(7)
    u = np.array([rng.uniform(-0.8, 0.8), rng.uniform(0.1, 0.5)])
    dist, tol = Disturbances.paper(), 1e-8
    ref = simulate_reference(
        arm, duration=0.002, controller=lambda t, q, v: u, disturbances=dist, output_dt=5e-4, rtol=1e-9, atol=1e-9
    )
    run = simulate(arm, lambda t, q, v: u, duration=0.002, disturbances=dist, output_dt=5e-4, stepping=Adaptive(tol=tol))
    elbow = arm.motor_v[1]
    assert np.max(np.abs(run.q[:, elbow] - ref.q[:, elbow])) < tol / 0.5
    assert np.max(np.linalg.norm(run.ends - ref.ends, axis=-1)) < tol


def random_low_torque(seed: int):
    """Seeded sines near the friction level (0.3-1.2 N m on motor 1, 0.1-0.5 N m on motor 2, 0.5-2.5 Hz)."""
    rng = np.random.default_rng(seed)
    amplitude = np.array([rng.uniform(0.3, 1.2), rng.uniform(0.1, 0.5)])
    frequency, phase = rng.uniform(0.5, 2.5, 2), rng.uniform(0.0, 2.0 * np.pi, 2)
    return lambda t, q=None, v=None: amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


STILL_TOO_SENSITIVE = pytest.mark.xfail(
    strict=True,
    reason="20 tol at the default and 80 tol at 1e-7 with the friction states in the error norm: stick-slip still "
    "amplifies the local errors beyond the bound on this input (docs/integrator.md, stick-slip)",
)


@pytest.mark.slow
@pytest.mark.parametrize("seed", [pytest.param(0, marks=STILL_TOO_SENSITIVE), 1])
def test_stick_slip_at_random_low_torques_within_the_tolerance_bound(seed):
    """2 x 10 arm, friction and cogging, 1 s of seeded random low torques at which the motors stick and slip:
    the fast path at tol within 20 tol of Radau (rtol 1e-8), at the default tol and at 1e-7.  20 tol is what
    the large-deflection motion keeps (3.9e-5 m at 5e-6 on this arm).  Seed 1 was 21 and 69 tol off before
    the friction states entered the error norm, 4.1 and 13 tol after."""
    arm = ArmModel.from_params(paper_arm(segments=10))
    dist, control = Disturbances.paper(), random_low_torque(seed)
    ref = simulate_reference(arm, duration=1.0, controller=control, disturbances=dist, output_dt=0.01, rtol=1e-8, atol=1e-8)
    for tol in (5e-6, 1e-7):
        run = simulate(arm, control, duration=1.0, disturbances=dist, output_dt=0.01, stepping=Adaptive(tol=tol))
        assert np.max(np.linalg.norm(run.ends - ref.ends, axis=-1)) < 20 * tol


def test_a_run_without_its_lab_signals_gets_the_same_ones_later():
    """simulate(signals=False) leaves deflection and tip acceleration out; with_signals adds exactly those of a full run."""
    from flexarm_pin.simulation.stepping import Fixed

    arm = ArmModel.from_params(paper_arm(segments=4))
    t = np.linspace(0.0, 0.3, 31)
    table = TorqueTable(t, np.stack([0.5 * np.sin(20 * t), -0.2 * np.sin(30 * t)], axis=1))
    kw = dict(duration=0.3, output_dt=0.01, stepping=Fixed(2e-3, order=2))
    full = simulate(arm, table, **kw)
    bare = simulate(arm, table, **kw, signals=False)
    assert bare.deflection is None and bare.tip_acceleration is None and full.deflection is not None
    np.testing.assert_array_equal(bare.ends, full.ends)
    np.testing.assert_array_equal(bare.a, full.a)
    added = bare.with_signals(arm)
    np.testing.assert_array_equal(added.deflection, full.deflection)
    np.testing.assert_array_equal(added.tip_acceleration, full.tip_acceleration)
    assert full.with_signals(arm) is full
    other = ArmModel.from_params(paper_arm(segments=3))
    with pytest.raises(ValueError, match="not the run's arm"):
        bare.with_signals(other)


def test_a_run_builds_at_most_one_data(monkeypatch):
    """A Data is 0.27 GB at nv = 198: simulate builds one when given none, and none when given one (the
    stepper, its lever arms, the link ends, the signals and the straight arm's reach all use it or none)."""
    built = []
    create = ArmModel.create_data
    monkeypatch.setattr(ArmModel, "create_data", lambda self: built.append(self) or create(self))
    arm = ArmModel.from_params(paper_arm(segments=4))  # reach, link lengths: not computed yet
    t = np.linspace(0.0, 0.1, 11)
    table = TorqueTable(t, np.stack([0.5 * np.sin(20 * t), -0.2 * np.sin(30 * t)], axis=1))
    run = simulate(arm, table, duration=0.1, disturbances=Disturbances.paper())
    assert built == [arm] and run.deflection is not None and run.reach > 0.0
    fresh = ArmModel.from_params(paper_arm(segments=4))
    simulate(fresh, table, duration=0.1, disturbances=Disturbances.paper(), data=fresh.model.createData())
    assert built == [arm]
