"""Prediction of a new record with an identified arm and its sensor models (``flexarm predict``).

identify's output directory (identified.toml: the arm and its ``[sensors]`` sensor models; fit.json:
the fit's steps) + a record CSV -> one run under the record's inputs (``problem.run_record``, the
fit's fixed steps) -> each sensor model's reading of its signal -> RMS errors relative to each
measured signal's RMS, predicted.csv, prediction.json, an overlay figure
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from flexarm_pin.config.arm_file import load_arm, read_toml
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.provenance import provenance
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.config import INPUTS, RecordInput
from flexarm_pin.identify.problem import run_record, signal_of
from flexarm_pin.identify.records import load_record, signal_unit
from flexarm_pin.identify.sensor_model import SensorModel, sensor_model_of, sensor_models_from_dict
from flexarm_pin.identify.synthetic import write_record
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.integrate import resolved_stepping
from flexarm_pin.simulation.stepping import Fixed


@dataclass(frozen=True)
class Identified:
    """What ``flexarm identify`` wrote that a prediction needs."""

    arm: ArmParams
    sensors: dict[str, SensorModel]  # signal -> its fitted sensor model
    units: dict[str, str]  # signal -> the unit its sensor reads in
    stepping: Fixed  # the fit's fixed steps


def load_identified(folder: str | Path) -> Identified:
    """identified.toml (arm and sensor models) and fit.json (the fit's steps) of an identify output directory."""
    folder = Path(folder)
    toml_path, fit_path = folder / "identified.toml", folder / "fit.json"
    for path in (toml_path, fit_path):
        if not path.is_file():
            raise ConfigError(f"{path} not found: give the output directory of flexarm identify")
    tables = sensor_models_from_dict(read_toml(toml_path).get("sensors"), "sensors")
    if not tables:
        raise ConfigError(f'{toml_path} has no sensor models ([sensors.<signal>] with kind = "sensor_model")')
    sensors = {name: sensor_model_of(t, f"{toml_path}: sensors.{name}") for name, t in tables.items()}
    units = {name: str(t.get("unit") or signal_unit(name)) for name, t in tables.items()}
    try:
        sim = json.loads(fit_path.read_text())["simulation"]
        stepping = Fixed(float(sim["dt"]), int(sim["order"]))
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise ConfigError(f"{fit_path}: cannot read the fit's simulation steps ({e})") from e
    return Identified(load_arm(toml_path), sensors, units, stepping)


def predict_record(identified: Identified, rec: RecordInput) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """The run's sample times (record time) and each identified signal the record holds, as its sensor reads it."""
    arm = ArmModel.from_params(identified.arm)
    run = run_record(arm, rec, stepping=identified.stepping, t_end=float(rec.record.t[-1]))
    names = [n for n in identified.sensors if n in rec.record.signals]
    readings = {n: identified.sensors[n].apply(run.t, signal_of(run, n, motor_v=arm.motor_v)) for n in names}
    return rec.record.t[: len(run.t)], readings


def predict_to_dir(identified_dir: str | Path, record_path: str | Path, out_dir: Path, *, inputs: str = "motor_angles") -> dict:
    """Predict the record with the identified arm and sensors; write prediction.json, predicted.csv and the figure.

    Returns prediction.json's contents: per signal, ``rms_error`` (measured - predicted, NaN samples
    left out), ``rms_measured`` and ``relative_rms_error`` (their ratio), in the sensor's unit.
    """
    from flexarm_pin.report.identify import plot_prediction, write_figures

    if inputs not in INPUTS:
        raise ConfigError(f"inputs must be one of {INPUTS}, got {inputs!r}")
    identified = load_identified(identified_dir)
    record = load_record(record_path, n_motors=identified.arm.n_links, units=identified.units)
    given = record.motor_angles if inputs == "motor_angles" else record.torques
    if given is None:
        column = "theta_<i>" if inputs == "motor_angles" else "tau_<i>"
        raise ConfigError(f"record {record.path}: inputs = {inputs!r}, but it has no {column} columns")
    names = [n for n in identified.sensors if n in record.signals]
    if not names:
        raise ConfigError(f"record {record.path} holds none of the identified signals ({', '.join(sorted(identified.sensors))})")
    rec = RecordInput(record, inputs, None, (float(record.t[0]), float(record.t[-1])), role="validation")
    t, predicted = predict_record(identified, rec)
    rows = []
    for name in names:
        measured = record.signals[name][: len(t)]
        keep = np.isfinite(measured)
        error = float(np.sqrt(np.mean((measured[keep] - predicted[name][keep]) ** 2)))
        scale = float(np.sqrt(np.mean(measured[keep] ** 2)))
        rows.append({
            "signal": name, "unit": identified.units[name], "rms_error": error, "rms_measured": scale,
            "relative_rms_error": error / scale if scale > 0 else float("inf"), "samples": int(keep.sum()),
        })  # fmt: skip
    summary = {
        "record": record.name,
        "path": str(record.path),
        "identified": str(identified_dir),
        "inputs": inputs,
        "signals": rows,
        "notes": list(record.notes),
        "provenance": provenance(integrator=resolved_stepping(ArmModel.from_params(identified.arm), identified.stepping)),
    }
    out_dir.mkdir(parents=True, exist_ok=True)
    figure = plot_prediction(t, record.signals, predicted, units=identified.units, title=f"{record.name}: measured and predicted")
    write_figures(out_dir, {"prediction_signals.png": figure})
    write_record(out_dir / "predicted.csv", ["t", *names], np.column_stack([t, *(predicted[n] for n in names)]))
    write_text_atomic(out_dir / "prediction.json", json.dumps(summary, indent=1))
    return summary
