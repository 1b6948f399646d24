"""Run files for other tools: npz -> MATLAB .mat or CSV (beside the plots, after the results).

* ``.mat`` (``scipy.io.savemat``): every array of the run file under its npz name
  (``t``, ``q``, ``v``, ``z``, ``tau``, ``ends``, ``ends_desired``, and any further
  signal the run holds; ``theta``, ``dtheta`` in place of ``q``, ``v`` for a run saved
  with save = "ends"), 1-D arrays as columns (K x 1), ``urdf`` and ``meta`` (JSON)
  as strings.
* ``.csv``: one row per sample, the columns of ``csv_columns``, a header of names
  carrying their units (``t_s,theta_1_rad,...``), full double precision.  A run checked for
  its accuracy (``simulate(check=True)``) ends with ``accuracy_estimate_m``, the same on every
  row: the first line stays the names, and every reader takes the file with no options.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from flexarm_pin.core.fileio import write_bytes_atomic, write_text_atomic
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.results import RunResult

FORMATS = (".mat", ".csv")
UNIT_TOKENS = {"m/s^2": "m_s2", "m/m": "m_m", "rad": "rad"}  # meta["units"] of a sensor_<name> -> CSV column unit
# (K, N) or (K, 2) signals a run file may hold beyond the contract's: name -> (column stem, unit)
SIGNALS = {
    "drive_torque": ("drive_torque_{i}", "Nm"),
    "root_moment": ("root_moment_{i}", "Nm"),
    "deflection": ("deflection_{i}", "m"),
    "drive_deflection": ("drive_deflection_{i}", "rad"),
}


def read_arrays(path: str | Path) -> dict[str, np.ndarray]:
    """Every array of a run file (npz), by name; ValueError naming the file if it is not one."""
    RunResult.load(path)  # checks the contract keys, with its error messages
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def export_mat(arrays: dict[str, np.ndarray], path: str | Path) -> None:
    """Write the run's arrays to a MATLAB file (v5) under their npz names, atomically."""
    from scipy.io import savemat

    out = {k: (str(a) if a.dtype.kind == "U" else a) for k, a in arrays.items()}
    buf = io.BytesIO()
    savemat(buf, out, oned_as="column", do_compression=True)
    write_bytes_atomic(path, buf.getvalue())


def csv_columns(arrays: dict[str, np.ndarray]) -> tuple[list[str], np.ndarray]:
    """Column names (with units) and the (K, C) table of a run's CSV.

    Columns: ``t_s``; per motor i ``theta_i_rad``, ``dtheta_i_rad_s`` (relative motor
    angles and rates, eq. 1; not in a run saved with save = "signals"), ``tau_i_Nm``
    (commanded), ``tau_f_i_Nm`` (friction, eq. 14; not with "signals");
    per link i ``end_i_x_m``, ``end_i_y_m`` and, with a desired path, ``end_desired_i_x_m``,
    ``end_desired_i_y_m``; then ``drive_torque_i_Nm``, ``root_moment_i_Nm``,
    ``deflection_i_m`` and ``tip_acceleration_x_m_s2``, ``tip_acceleration_y_m_s2`` where
    the run holds them; then every named instrument, ``sensor_<name>_<unit>`` (a strain gauge's
    ``m_m``, an encoder's ``rad``) or, per axis of an accelerometer, ``sensor_<name>_<axis>_m_s2``;
    last, for a checked run (``meta["accuracy_estimate_m"]``), ``accuracy_estimate_m``, the run's one
    estimate (m) on every row, as a tidy table repeats a run's attributes.
    """
    arm = ArmModel.from_urdf(str(arrays["urdf"]))
    n = arm.n_motors
    motors = range(1, n + 1)
    names, cols = ["t_s"], [arrays["t"][:, None]]

    def add(stem: str, unit: str, block: np.ndarray) -> None:
        names.extend(f"{stem.format(i=i)}_{unit}" for i in motors)
        cols.append(block)

    if "q" in arrays:
        add("theta_{i}", "rad", arrays["q"][:, arm.motor_v])
        add("dtheta_{i}", "rad_s", arrays["v"][:, arm.motor_v])
    elif "theta" in arrays:  # a run saved with save = "ends"
        add("theta_{i}", "rad", arrays["theta"])
        add("dtheta_{i}", "rad_s", arrays["dtheta"])
    add("tau_{i}", "Nm", arrays["tau"])
    if "z" in arrays:
        add("tau_f_{i}", "Nm", arrays["z"])
    for key, stem in (("ends", "end"), ("ends_desired", "end_desired")):
        if key in arrays:
            ends = arrays[key]
            names.extend(f"{stem}_{i}_{axis}_m" for i in motors for axis in "xy")
            cols.append(ends.reshape(len(ends), -1))
    for key, (stem, unit) in SIGNALS.items():
        if key in arrays:
            add(stem, unit, arrays[key])
    if "tip_acceleration" in arrays:
        names += ["tip_acceleration_x_m_s2", "tip_acceleration_y_m_s2"]
        cols.append(arrays["tip_acceleration"])
    meta = json.loads(str(arrays["meta"])) if "meta" in arrays else {}
    for key in sorted(k for k in arrays if k.startswith("sensor_")):
        unit = UNIT_TOKENS.get(meta.get("units", {}).get(key), "unit_not_recorded")
        x = np.asarray(arrays[key], dtype=float).reshape(len(arrays["t"]), -1)
        if arrays[key].ndim == 1:
            names.append(f"{key}_{unit}")
        else:
            axes = meta.get("sensor_axes", {}).get(key) or [str(c) for c in range(x.shape[1])]
            names.extend(f"{key}_{axis}_{unit}" for axis in axes)
        cols.append(x)
    if "accuracy_estimate_m" in meta:  # last: the columns before it keep their places
        names.append("accuracy_estimate_m")
        cols.append(np.full((len(arrays["t"]), 1), float(meta["accuracy_estimate_m"])))
    return names, np.hstack([np.asarray(c, dtype=float) for c in cols])


def export_csv(arrays: dict[str, np.ndarray], path: str | Path) -> None:
    """Write the run as CSV (``csv_columns``), atomically, every value to 17 significant digits."""
    names, table = csv_columns(arrays)
    buf = io.StringIO()
    np.savetxt(buf, table, delimiter=",", header=",".join(names), comments="", fmt="%.17g")
    write_text_atomic(path, buf.getvalue())


def export_run(run_path: str | Path, out: str | Path) -> Path:
    """Export the run file ``run_path`` to ``out`` (.mat or .csv, by its extension)."""
    out = Path(out)
    if out.suffix.lower() not in FORMATS:
        raise ConfigError(f"output {out} must end in {' or '.join(FORMATS)}")
    arrays = read_arrays(run_path)
    (export_mat if out.suffix.lower() == ".mat" else export_csv)(arrays, out)
    return out
