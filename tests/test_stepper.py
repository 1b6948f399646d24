"""``stepper.ImexBdf.step`` driven on its own, step by step, as scipy's ``OdeSolver.step``: a rigid link held
by a PD is a linear spring-mass-damper, J q'' = -kp q - kd q', whose exact solution is known."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from flexarm_pin.control.controllers import JointPD
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepper import ImexBdf, StepControl
from flexarm_pin.simulation.stepping import Adaptive, Fixed

KP, KD = 40.0, 0.3  # N m/rad, N m s/rad: a lightly damped spring (zeta ~ 0.09, period ~ 0.27 s)
Q0 = 0.3  # rad, released at rest
LENGTH = 0.5  # m: the link's lever arm, the tip error's weight on the joint angle


@pytest.fixture(scope="module")
def spring_mass():
    """(arm, its PD, exact (q, v) as a function of t): horizontal, so the one joint feels only the PD."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(rigid=True, length=LENGTH, mass=0.4, hub_inertia=0.01),)))
    assert arm.nv == 1 and not np.any(arm.stiffness) and not np.any(arm.damping)
    inertia = pin.crba(arm.model, arm.create_data(), arm.neutral())[0, 0]  # kg m^2, constant for one joint
    w0 = np.sqrt(KP / inertia)
    zeta = KD / (2.0 * np.sqrt(KP * inertia))
    wd = w0 * np.sqrt(1.0 - zeta**2)

    def exact(t: float) -> tuple[float, float]:
        decay = np.exp(-zeta * w0 * t)
        q = Q0 * decay * (np.cos(wd * t) + zeta * w0 / wd * np.sin(wd * t))
        v = -Q0 * decay * w0**2 / wd * np.sin(wd * t)
        return q, v

    return arm, JointPD.holding(arm, [0.0], kp=[KP], kd=[KD]), exact


def started(arm: ArmModel, control: StepControl, order: int) -> ImexBdf:
    stepper = ImexBdf(arm, Disturbances(), order, control=control)
    stepper.reset(0.0, [Q0], [0.0], np.zeros(1))
    return stepper


@pytest.mark.parametrize("tol", [1e-6, 1e-8])
def test_adaptive_steps_keep_each_local_error_within_tol_and_the_solution_within_their_sum(spring_mass, tol):
    """Every accepted step's error estimate is within tol; the global error in the angle stays within the sum
    of the local ones, n_steps * tol / LENGTH (the oscillator neither grows nor shrinks an error much over
    seven lightly damped periods); rejections happen inside ``step``, each reported with a smaller next try."""
    arm, pd, exact = spring_mass
    control = StepControl(Adaptive(tol=tol, max_dt=1e-2, order=3), t_end=2.0, output_dt=0.01)
    stepper = started(arm, control, 3)
    tries: list[list[float]] = []
    worst, times = 0.0, [0.0]
    while stepper.time < 2.0:
        tries.append([])
        h = stepper.step(pd, on_rejected=lambda t, h_next: tries[-1].append(h_next))
        assert stepper.time == times[-1] + h and 0 < h <= 1e-2 and stepper.last_error <= tol
        assert all(later < earlier for earlier, later in zip(tries[-1], tries[-1][1:], strict=False))
        times.append(stepper.time)
        worst = max(worst, abs(stepper.Y[0][0] - exact(stepper.time)[0]))
    n = len(times) - 1
    assert stepper.time == pytest.approx(2.0, abs=1e-12)  # the last step ends the run, no sliver left
    assert sum(len(t) for t in tries) == control.rejected > 0
    assert worst < n * tol / LENGTH
    assert worst > tol / LENGTH  # the bound is not vacuous: the run does err
    # simulate is a loop over the same step: the same accepted steps, bit for bit
    run = simulate(arm, pd, duration=2.0, q0=[Q0], stepping=Adaptive(tol=tol, max_dt=1e-2, order=3), output_dt=0.01)
    assert run.n_steps == n and run.meta["rejected"] == control.rejected
    np.testing.assert_array_equal(run.step_times, times[1:])


def test_fixed_steps_land_on_the_samples_and_converge_at_bdf2s_order(spring_mass):
    """Fixed BDF2 steps of h: every step ends on its multiple of h exactly; halving h divides the largest
    angle error by 4 (second order), against the exact solution."""
    arm, pd, exact = spring_mass
    errors = []
    for h in (4e-3, 2e-3, 1e-3):
        stepper = started(arm, StepControl(Fixed(h, order=2), t_end=1.0, output_dt=h), 2)
        worst = 0.0
        for k in range(1, round(1.0 / h) + 1):
            assert stepper.step(pd, next_sample=k * h) == h
            assert stepper.time == k * h  # landed, not merely close
            worst = max(worst, abs(stepper.Y[0][0] - exact(stepper.time)[0]))
        errors.append(worst)
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all((3.6 < ratios) & (ratios < 4.4)), ratios


def test_step_needs_a_step_control(spring_mass):
    arm, pd, _ = spring_mass
    stepper = ImexBdf(arm, Disturbances(), 2)
    stepper.reset(0.0, [Q0], [0.0], np.zeros(1))
    with pytest.raises(RuntimeError, match="needs a StepControl"):
        stepper.step(pd)
    y1, _ = stepper.attempt(1e-3, pd)  # one unchecked step of a given length needs none
    assert y1.shape == (3,) and stepper.time == 0.0  # not accepted


def test_the_driver_identity_benchmark_records_and_compares(tmp_path):
    """``benchmarks/driver_identity.py`` on its two gravity-arm cases: a record, then a comparison with it."""
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).resolve().parents[1] / "benchmarks" / "driver_identity.py"
    record = tmp_path / "record.npz"
    for args in (["--save", str(record)], ["--against", str(record)]):
        res = subprocess.run([sys.executable, str(script), "-k", "gravity", *args], capture_output=True, text=True, timeout=300)
        assert res.returncode == 0, res.stderr
    lines = [line for line in res.stdout.splitlines() if line.startswith("gravity")]
    assert len(lines) == 2 and all(line.split()[-3] == "0" for line in lines), res.stdout  # max |diff|, each case
    assert res.stdout.strip().endswith("identical: every step count and every sample")
