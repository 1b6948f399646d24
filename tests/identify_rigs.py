"""Synthetic rigs for the identification tests: true arms, motions, records and configs written to a folder."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import arm_to_toml
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.synthetic import rest_to_rest, synthetic_record, write_record
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

STRAIN_FILTER = SensorModel(filter_order=2, cutoff_hz=2.0)  # the 2 Hz second-order low-pass of the strain gauges


def rigid_flexible(segments: int = 4) -> ArmParams:
    """A rigid first link and a flexible second one with a payload (the true arm)."""
    return ArmParams(
        links=(LinkParams(rigid=True, length=0.3, mass=0.3), LinkParams(segments=segments, EI=5.0, damping=0.1)),
        payload=PayloadParams(mass=0.15, inertia=0.002),
    )


def two_flexible(segments: int = 3) -> ArmParams:
    """Two flexible links with a payload (the true arm)."""
    return ArmParams(
        links=(
            LinkParams(segments=segments, length=0.4, EI=8.0, damping=0.08),
            LinkParams(segments=segments, EI=4.0, damping=0.08),
        ),
        payload=PayloadParams(mass=0.12, inertia=0.002),
    )


def moves(*, angles=(0.6, -0.5), t0=0.2, t1=0.8, lag=0.1):
    """Quintic rest-to-rest moves of both motors (the second ``lag`` s later), then rest."""

    def motion(t):
        a = rest_to_rest(t, t0=t0, t1=t1, angle=angles[0])
        b = rest_to_rest(t, t0=t0 + lag, t1=t1 + lag, angle=angles[1])
        return np.array([a[0], b[0]]), np.array([a[1], b[1]]), np.array([a[2], b[2]])

    return motion


def write_rig(
    folder: Path,
    true: ArmParams,
    start: ArmParams,
    *,
    sensors: dict[str, SensorModel],
    parameters: dict[str, tuple[float, float]],
    duration: float = 3.0,
    fit_window=(0.0, 2.5),
    validation_window=(2.5, 3.0),
    motion=None,
    seed: int = 1,
    noise: float = 0.01,
    extra: str = "",
    dt: float | None = 1e-3,
    record_extra: str = "",
    offsets: dict[str, float] | None = None,
    torques: bool = False,
) -> tuple[Path, dict[str, float]]:
    """record.csv, arm.toml (the start values) and identify.toml in ``folder``: the config path and the true noise levels.

    ``dt`` is the fit's fixed step (s; None: the config's default): 1 ms keeps the tests quick; its
    bias (EI up 1-2 standard errors, about 0.05 %) is far inside their tolerances; ``record_extra`` goes into the
    [[record]] table; ``torques``: the record holds the drives' torques too;
    ``offsets`` (signal -> value) are added to the recorded signals (a sensor bias).
    """
    folder.mkdir(parents=True, exist_ok=True)
    header, rows, levels = synthetic_record(
        true, motion or moves(), duration=duration, sensors=sensors, noise=noise, seed=seed, torques=torques
    )
    for name, offset in (offsets or {}).items():
        rows[:, header.index(name)] += offset
    write_record(folder / "record.csv", header, rows)
    (folder / "arm.toml").write_text(arm_to_toml(start))
    lines = [
        'arm = "arm.toml"',
        f"fit_window = [{fit_window[0]}, {fit_window[1]}]",
        f"validation_window = [{validation_window[0]}, {validation_window[1]}]",
        extra,
        f"[simulation]\ndt = {dt}" if dt is not None else "",
        "[[record]]",
        'file = "record.csv"',
        record_extra,
    ]
    for name, s in sensors.items():
        lines.append(f"[sensors.{name}]")
        if s.filter_order:
            lines += [f"filter_order = {s.filter_order}", f"cutoff_hz = {s.cutoff_hz}", f"damping_ratio = {s.damping_ratio}"]
    for key, (lo, hi) in parameters.items():
        lines += ["[[parameter]]", f'key = "{key}"', f"bounds = [{lo}, {hi}]"]
    config = folder / "identify.toml"
    config.write_text("\n".join(lines) + "\n")
    return config, levels


def off(arm: ArmParams, *, ei: float = 1.0, damping: float = 1.0, mass: float = 1.0) -> ArmParams:
    """``arm`` with every flexible link's EI and damping and the payload mass scaled: a start away from the truth."""
    links = tuple(link if link.rigid else replace(link, EI=link.EI * ei, damping=link.damping * damping) for link in arm.links)
    return replace(arm, links=links, payload=replace(arm.payload, mass=arm.payload.mass * mass))
