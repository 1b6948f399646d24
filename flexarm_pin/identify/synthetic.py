"""Synthetic records: what a rig would log, made by the model itself (to try and test identification).

motor angles -> integrator (tight adaptive steps) -> signals -> sensor models -> noise -> record CSV

The record holds ``t``, ``theta_<i>`` (the prescribed motor angles) and the named signals as read
through their sensor models, with seeded white noise of a given fraction of each signal's RMS.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path

import numpy as np

from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.integrate import sample_times, simulate
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.stepping import Adaptive

RECORD_TOL = 1e-9  # m, local tip error of the runs that make synthetic records


def rest_to_rest(t: np.ndarray, *, t0: float, t1: float, angle: float) -> np.ndarray:
    """(theta, dtheta, ddtheta) of a quintic move from 0 to ``angle`` (rad) between t0 and t1 (s), at rest outside."""
    s = np.clip((np.asarray(t, dtype=float) - t0) / (t1 - t0), 0.0, 1.0)
    inside = (s > 0) & (s < 1)
    T = t1 - t0
    theta = angle * (10 * s**3 - 15 * s**4 + 6 * s**5)
    rate = np.where(inside, angle * (30 * s**2 - 60 * s**3 + 30 * s**4) / T, 0.0)
    acc = np.where(inside, angle * (60 * s - 180 * s**2 + 120 * s**3) / T**2, 0.0)
    return np.array([theta, rate, acc])


def synthetic_record(
    arm: ArmParams,
    motion: Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]],
    *,
    duration: float,
    sensors: Mapping[str, SensorModel],
    noise: float,
    seed: int,
    rate_hz: float = 1000.0,
    torques: bool = False,
) -> tuple[list[str], np.ndarray, dict[str, float]]:
    """A record of ``arm`` driven along ``motion`` (every motor prescribed): header, rows (K, C), noise levels.

    ``noise`` is the white noise's standard deviation as a fraction of each signal's RMS (e.g. 0.01);
    returns the noise levels used, signal -> standard deviation (signal units).  ``torques``: the
    record also holds ``tau_<i>``, the torques the drives applied (noise-free), for torque-driven fits.
    """
    from flexarm_pin.identify.problem import signal_of

    model = ArmModel.from_params(arm)
    prescribed = PrescribedMotion(tuple(range(model.n_motors)), motion)
    q0, v0 = initial_state(model, equilibrium=model.has_gravity, prescribed=prescribed)
    dt = 1.0 / rate_hz
    run = simulate(model, duration=duration, output_dt=dt, stepping=Adaptive(RECORD_TOL), q0=q0, v0=v0, prescribed=prescribed)
    t = sample_times(duration, dt)
    rng = np.random.default_rng(seed)
    theta = np.array([prescribed(float(x))[0] for x in t])
    columns, levels = [t, *theta.T], {}
    names = [f"theta_{i}" for i in range(1, model.n_motors + 1)]
    if torques:
        assert run.drive_torque is not None
        columns += list(run.drive_torque.T)
        names += [f"tau_{i}" for i in range(1, model.n_motors + 1)]
    for name, sensor in sensors.items():
        y = sensor.apply(run.t, signal_of(run, name, motor_v=model.motor_v))
        levels[name] = noise * float(np.sqrt(np.mean(y**2)))
        columns.append(y + rng.normal(0.0, levels[name], size=y.shape))
    header = ["t", *names, *sensors]
    return header, np.column_stack(columns), levels


def write_record(path: str | Path, header: list[str], rows: np.ndarray) -> None:
    """A record CSV (header line, then one line per sample, full precision), written atomically."""
    lines = [",".join(header), *(",".join(repr(float(x)) for x in row) for row in rows)]
    write_text_atomic(path, "\n".join(lines) + "\n")
