"""Measured records: a rig's CSV logs read, checked, cleaned and put on a uniform grid for fitting.

measured CSV -> (this module) ``Record`` (t, motor angles and/or torques, signals) -> model fit

A record holds ``t`` (s), the inputs of the run (motor angles ``theta_<i>``, rad, and/or torques
``tau_<i>``, N m, as motor angle and torque tables name them) and measured signals, named like
the run's signals (``sensors``): ``root_moment_<i>`` (N m), ``deflection_<i>`` (m), ``tip_x``,
``tip_y`` (m), ``tip_acceleration_x``, ``tip_acceleration_y`` (m/s^2), ``drive_torque_<i>`` (N m),
``drive_deflection_<i>`` (rad, a compliant drive's twist: a link-side encoder's angle minus the
motor's), ``tip_angle_<i>`` (rad, link i's end slope relative to its hub), motors and links 1-based, and
``sensor_<name>`` (an accelerometer's axis ``sensor_<name>_x``), a named instrument of the arm file
(``flexarm export`` writes them with a unit suffix, dropped here).  The unit-suffixed names of ``flexarm export`` (``t_s``,
``root_moment_1_Nm``, ...) are read as the bare ones, ``end_<N>_x_m`` / ``end_<N>_y_m`` of the
last link as ``tip_x`` / ``tip_y``; the export's other columns (rates, friction torques, inner
link ends, desired ends, a checked run's accuracy estimate) are left out, and said so.  Any other column is an error.

Cleaning, in this order, each step said in ``Record.notes``: rows without a time dropped; NaN
runs in the inputs filled by linear interpolation up to ``max_input_gap_s`` (longer: an error);
the samples put on a uniform grid (linear interpolation; anti-aliased first, by a zero-phase
Butterworth low-pass, when the new rate is lower); a bias removed over a quiet window.  Signals
keep their NaNs: a grid point is NaN when a neighbouring sample is NaN or when it falls in a gap
of the time column longer than 2.5 sample intervals; the fit leaves such samples out.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

import numpy as np
from scipy import signal

from flexarm_pin.core.fileio import read_csv_table
from flexarm_pin.errors import ConfigError

UNITS = {
    "root_moment": "N m",
    "deflection": "m",
    "tip": "m",
    "tip_acceleration": "m/s^2",
    "drive_torque": "N m",
    "drive_deflection": "rad",
    "tip_angle": "rad",
}
"""The unit of each signal stem (``tip`` covers ``tip_x``, ``tip_y``)."""

_SIGNAL = re.compile(r"(root_moment|deflection|drive_torque|drive_deflection|tip_angle)_(\d+)$|(tip|tip_acceleration)_[xy]$")
_SENSOR = re.compile(r"sensor_[A-Za-z0-9_]+$")  # a named instrument of the arm file (an accelerometer's axis: _x, _y)
_SENSOR_SUFFIXES = ("_unit_not_recorded", "_m_s2", "_m_m", "_rad")  # ``export.UNIT_TOKENS``
_INPUT = re.compile(r"(theta|tau)_(\d+)$")
# unit suffixes of ``export.csv_columns``, by the stem they follow (longest first: ``_m_s2`` before ``_m``)
_SUFFIXES = (
    ("_m_s2", ("tip_acceleration",)),
    ("_rad_s", ("dtheta",)),
    ("_Nm", ("tau", "tau_f", "root_moment", "drive_torque")),
    ("_rad", ("theta", "drive_deflection")),
    ("_m", ("deflection", "tip", "end", "end_desired")),
    ("_s", ("t",)),
)
_STEM = re.compile(r"(.+?)(?:_\d+)?(?:_[xy])?$")
_LEFT_OUT = ("dtheta", "tau_f", "end_desired", "accuracy_estimate_m")  # export columns that are no record column
_GAP_FACTOR = 2.5  # a time step longer than this many median intervals is a gap, not jitter
_UNIFORM = 1e-6  # relative jitter of the time steps below which a grid is uniform


class RecordError(ConfigError):
    """A measured record that cannot be read or used; the message names the file and the problem (a ConfigError)."""


@dataclass(frozen=True)
class Record:
    """A measured record on a uniform time grid.

    Attributes
    ----------
    name : str
        The file's stem, a label.
    path : str
        The file, as given.
    t : ndarray (K,)
        s, uniform, increasing.
    motor_angles, torques : ndarray (K, n_motors) or None
        rad and N m, the inputs of the run, NaN-free.
    signals : Mapping[str, ndarray (K,)]
        The measured signals by name, NaN where the record has no valid sample.
    notes : tuple of str
        What was done to the data, in words.
    """

    name: str
    path: str
    t: np.ndarray
    motor_angles: np.ndarray | None
    torques: np.ndarray | None
    signals: Mapping[str, np.ndarray]
    notes: tuple[str, ...]

    @property
    def rate_hz(self) -> float:
        """Hz, the sample rate of the grid."""
        return (self.t.size - 1) / (self.t[-1] - self.t[0])


def signal_unit(name: str) -> str:
    """The unit of a signal name (``root_moment_2`` -> "N m")."""
    m = _STEM.match(name)
    return UNITS[m.group(1)] if m and m.group(1) in UNITS else ""


def load_record(
    path: str | Path,
    *,
    n_motors: int,
    rate_hz: float | None = None,
    bias_window: tuple[float, float] | None = None,
    bias_signals: Sequence[str] | None = None,
    max_input_gap_s: float = 0.02,
    units: Mapping[str, str] | None = None,
) -> Record:
    """Read, check and clean a measured record (CSV) of an arm with ``n_motors`` motors (module docstring).

    Parameters
    ----------
    rate_hz : float, optional
        Hz, the grid to put the record on; default: the record's own rate (a non-uniform
        record: its median rate rounded to two significant digits).
    bias_window : (t0, t1), optional
        s, a quiet window: the mean of each of ``bias_signals`` (default: every signal) over it
        is subtracted.
    units : mapping, optional
        signal -> the unit its sensor reads in, for the notes (default: the model signal's, ``signal_unit``).
    max_input_gap_s : float
        s, the longest NaN run of an input that is interpolated (at an end of the record, the
        nearest value is held); a longer one is an error.

    Raises
    ------
    RecordError
        The file is missing, empty or malformed, has no ``t`` or no inputs, its times are not
        increasing, its inputs name other motors than the arm's, or a window is not covered.
    """
    where = f"record {path}"
    try:
        header, data = read_csv_table(path, "record", missing=math.nan)
    except ValueError as e:
        raise RecordError(str(e)) from e
    if rate_hz is not None and not (math.isfinite(rate_hz) and rate_hz > 0):
        raise RecordError(f"{where}: rate_hz must be a positive number, got {rate_hz!r}")
    if bias_signals is not None and bias_window is None:
        raise RecordError(f"{where}: bias_signals need a bias_window")
    columns, notes = _columns(header, n_motors, where)
    if np.any(np.isinf(data)):
        raise RecordError(f"{where}: holds infinite values")
    notes = list(notes)

    t, data = _timed_rows(data[:, columns.pop("t")], data, where, notes)
    inputs = _inputs(t, data, columns, n_motors, max_input_gap_s, where, notes)
    raw = {name: data[:, j] for name, j in columns.items()}
    grid, how = _grid(t, rate_hz)
    if how:
        notes.append(how)
        inputs = {k: np.column_stack([_resample(t, u, grid, gaps=False) for u in v.T]) for k, v in inputs.items()}
        raw = {k: _resample(t, v, grid, gaps=True) for k, v in raw.items()}
    signals = _valid_signals(raw, notes)
    if bias_window is not None:
        _remove_bias(grid, signals, bias_window, bias_signals, where, notes, units)

    for a in (grid, *inputs.values(), *signals.values()):
        a.setflags(write=False)
    return Record(
        name=Path(path).stem,
        path=str(path),
        t=grid,
        motor_angles=inputs.get("theta"),
        torques=inputs.get("tau"),
        signals=MappingProxyType(signals),
        notes=tuple(notes),
    )


def _timed_rows(t: np.ndarray, data: np.ndarray, where: str, notes: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """(t, data) without the rows that have no time; RecordError unless the times increase strictly."""
    keep = ~np.isnan(t)
    if not keep.all():
        notes.append(f"{np.count_nonzero(~keep)} rows without a time left out")
    t, data = t[keep], data[keep]
    if t.size < 2:
        raise RecordError(f"{where}: needs at least two rows with a time")
    steps = np.diff(t)
    if np.any(steps == 0.0):
        k = int(np.argmax(steps == 0.0))
        raise RecordError(f"{where}: t repeats {t[k]:g} s (duplicate rows)")
    if np.any(steps < 0.0):
        k = int(np.argmax(steps < 0.0))
        raise RecordError(f"{where}: t must increase, it goes from {t[k]:g} s back to {t[k + 1]:g} s")
    return t, data


def _inputs(
    t: np.ndarray, data: np.ndarray, columns: dict[str, int], n_motors: int, max_gap: float, where: str, notes: list[str]
) -> dict[str, np.ndarray]:
    """The input tables ("theta", "tau") the record has, NaN runs filled; their columns popped from ``columns``."""
    inputs = {}
    for kind in ("theta", "tau"):
        idx = [columns.pop(f"{kind}_{i}") for i in range(1, n_motors + 1) if f"{kind}_{i}" in columns]
        if idx:
            names = [f"{kind}_{i}" for i in range(1, n_motors + 1)]
            inputs[kind] = _fill_inputs(t, data[:, idx], max_gap, names, where, notes)
    return inputs


def _valid_signals(raw: dict[str, np.ndarray], notes: list[str]) -> dict[str, np.ndarray]:
    """The signals with at least one valid sample; the NaN samples and the empty signals said in ``notes``."""
    signals = {}
    for name, y in raw.items():
        bad = int(np.count_nonzero(np.isnan(y)))
        if bad == y.size:
            notes.append(f"{name} has no valid sample: left out")
            continue
        if bad:
            notes.append(f"{bad} NaN samples of {name} left out")
        signals[name] = y
    return signals


def _remove_bias(
    grid: np.ndarray,
    signals: dict[str, np.ndarray],
    bias_window: tuple[float, float],
    bias_signals: Sequence[str] | None,
    where: str,
    notes: list[str],
    units: Mapping[str, str] | None = None,
) -> None:
    """Subtract from each of ``bias_signals`` (default: every signal) its mean over ``bias_window``, in place;
    the note gives each mean in ``units`` (signal -> its sensor's unit; default: ``signal_unit``)."""
    names = list(signals) if bias_signals is None else list(bias_signals)
    unknown = [s for s in names if s not in signals]
    if unknown:
        raise RecordError(f"{where}: bias_signals {unknown} are not signals of the record (it has {sorted(signals)})")
    sl = _window(grid, bias_window, "bias window", where)
    removed = []
    for s in names:
        window = signals[s][sl]
        if np.all(np.isnan(window)):
            raise RecordError(f"{where}: {s} has no valid sample in the bias window {bias_window[0]:g}-{bias_window[1]:g} s")
        b = float(np.nanmean(window))
        signals[s] = signals[s] - b
        removed.append(f"{s} {b:.4g} {(units or {}).get(s) or signal_unit(s)}".rstrip())
    if removed:
        notes.append(f"bias removed over {bias_window[0]:g}-{bias_window[1]:g} s: " + ", ".join(removed))


def window_slice(record: Record, window: tuple[float, float], *, what: str) -> slice:
    """The samples of ``record`` in the window [t0, t1] (s); RecordError if the record does not cover it.

    ``what`` names the window in the message ("validation window").
    """
    return _window(record.t, window, what, f"record {record.path}")


def _window(t: np.ndarray, window: tuple[float, float], what: str, where: str) -> slice:
    try:
        t0, t1 = (float(x) for x in window)
    except (TypeError, ValueError) as e:
        raise RecordError(f"{where}: the {what} must be two times (t0, t1) in s, got {window!r}") from e
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise RecordError(f"{where}: the {what} {window!r} must be finite times with t0 < t1")
    tol = 1e-9 * max(abs(t[-1]), t[-1] - t[0])
    if t0 < t[0] - tol or t1 > t[-1] + tol:
        raise RecordError(f"{where} covers {t[0]:g}-{t[-1]:g} s; the {what} {t0:g}-{t1:g} s is not covered")
    return slice(int(np.searchsorted(t, t0 - tol, "left")), int(np.searchsorted(t, t1 + tol, "right")))


def _columns(header: list[str], n_motors: int, where: str) -> tuple[dict[str, int], list[str]]:
    """Bare column name -> column index, and notes on the columns left out; RecordError on the rest."""
    if isinstance(n_motors, bool) or not isinstance(n_motors, int) or n_motors < 1:
        raise RecordError(f"{where}: n_motors must be a positive integer, got {n_motors!r}")
    columns: dict[str, int] = {}
    left_out, unknown, suffixed = [], [], False
    for j, raw in enumerate(header):
        name = raw
        if _SENSOR.match(raw):  # an exported instrument: its unit suffix dropped
            for suffix in _SENSOR_SUFFIXES:
                if raw.endswith(suffix) and len(raw) > len("sensor_") + len(suffix):
                    name, suffixed = raw[: -len(suffix)], True
                    break
            if name in columns:
                raise RecordError(f"{where}: column {name!r} appears twice")
            columns[name] = j
            continue
        for suffix, stems in _SUFFIXES:
            stem = _STEM.match(raw[: -len(suffix)]) if raw.endswith(suffix) else None
            if stem and stem.group(1) in stems:
                name, suffixed = raw[: -len(suffix)], True
                break
        end = re.fullmatch(r"end_(\d+)_([xy])", name)
        stem = _STEM.match(name)
        if end and int(end.group(1)) == n_motors:
            name = f"tip_{end.group(2)}"
        elif (end and 1 <= int(end.group(1)) < n_motors) or (stem and stem.group(1) in _LEFT_OUT):
            left_out.append(raw)
            continue
        numbered = _SIGNAL.match(name) or _INPUT.match(name) or end
        index = numbered.group(1 if numbered is end else 2) if numbered else None
        if name != "t" and numbered is None:
            unknown.append(raw)
            continue
        if index is not None and not 1 <= int(index) <= n_motors:
            raise RecordError(f"{where}: column {raw!r} names motor or link {int(index)}; the arm has {n_motors} motors")
        if name in columns:
            raise RecordError(f"{where}: column {name!r} appears twice")
        columns[name] = j
    if unknown:
        raise RecordError(
            f"{where}: unknown columns {unknown} (a record has t, theta_<i>, tau_<i>, root_moment_<i>, "
            "deflection_<i>, tip_angle_<i>, tip_x, tip_y, tip_acceleration_x, tip_acceleration_y, drive_torque_<i>, "
            "drive_deflection_<i>, sensor_<name>)"
        )
    if "t" not in columns:
        raise RecordError(f"{where}: has no time column t")
    for kind, label in (("theta", "motor angle"), ("tau", "torque")):
        have = sorted(int(k.split("_")[1]) for k in columns if _INPUT.match(k) and k.startswith(kind + "_"))
        if have and have != list(range(1, n_motors + 1)):
            names = ", ".join(f"{kind}_{i}" for i in have)
            raise RecordError(
                f"{where}: {label} columns {names}: the arm has {n_motors} motors, give {kind}_1..{kind}_{n_motors}"
            )
    if not any(_INPUT.match(k) for k in columns):
        raise RecordError(f"{where}: has no inputs (motor angles theta_<i> or torques tau_<i>)")
    notes = ["read as an exported run (unit suffixes dropped)"] if suffixed else []
    if left_out:
        notes.append(f"columns left out: {', '.join(left_out)}")
    return columns, notes


def _nan_runs(bad: np.ndarray) -> list[tuple[int, int]]:
    """(first, last + 1) of every run of True in ``bad``."""
    edges = np.diff(np.concatenate(([0], bad.astype(np.int8), [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True))


def _fill_inputs(t, u, max_gap_s, names, where, notes) -> np.ndarray:
    """The inputs u (K, n) with their NaN runs interpolated linearly; RecordError for a run, or a
    step of the time column, longer than max_gap_s."""
    steps = np.diff(t)
    if np.any(steps > max_gap_s):
        k = int(np.argmax(steps > max_gap_s))
        raise RecordError(
            f"{where}: no row over {t[k]:g}-{t[k + 1]:g} s, a gap in the inputs longer than max_input_gap_s = {max_gap_s:g} s"
        )
    u = u.copy()
    for j in range(u.shape[1]):
        runs = _nan_runs(np.isnan(u[:, j]))
        if not runs:
            continue
        if len(runs) == 1 and runs[0] == (0, t.size):
            raise RecordError(f"{where}: input {names[j]} has no valid sample")
        spans = [t[min(b, t.size - 1)] - t[max(a - 1, 0)] for a, b in runs]
        for (a, b), span in zip(runs, spans, strict=True):
            if span > max_gap_s:
                raise RecordError(
                    f"{where}: input {names[j]} has no value over {t[a]:g}-{t[b - 1]:g} s ({span:g} s), "
                    f"longer than max_input_gap_s = {max_gap_s:g} s"
                )
        ok = ~np.isnan(u[:, j])
        u[~ok, j] = np.interp(t[~ok], t[ok], u[ok, j])
        notes.append(f"{np.count_nonzero(~ok)} NaN samples of {names[j]} interpolated linearly (longest gap {max(spans):g} s)")
    return u


def _grid(t: np.ndarray, rate_hz: float | None) -> tuple[np.ndarray, str]:
    """The uniform grid (from t[0]) and what resampling it takes, in words ("" if none)."""
    steps = np.diff(t)
    median = float(np.median(steps))
    uniform = float(np.max(np.abs(steps - median))) <= _UNIFORM * median
    own = 1.0 / median
    if rate_hz is None:
        if uniform:
            return t, ""
        rate_hz = float(f"{own:.2g}")
    elif uniform and abs(rate_hz - own) <= _UNIFORM * own:
        return t, ""
    n = int(math.floor((t[-1] - t[0]) * rate_hz * (1 + 1e-12))) + 1
    grid = t[0] + np.arange(n) / rate_hz
    mean = (t.size - 1) / (t[-1] - t[0])
    how = f"resampled from {mean:.4g} Hz{'' if uniform else ' (non-uniform)'} to {rate_hz:g} Hz (linear interpolation"
    if rate_hz < 0.99 * mean:
        how += f"; anti-aliased first, zero-phase Butterworth low-pass of order 8 at {0.8 * rate_hz / 2:g} Hz"
    return grid, how + ")"


def _resample(t: np.ndarray, y: np.ndarray, grid: np.ndarray, *, gaps: bool) -> np.ndarray:
    """y (K,) on t, linearly interpolated onto ``grid``, anti-aliased for a lower rate; NaN runs stay
    NaN, and with ``gaps`` so do grid points inside a gap of the time column."""
    mean = (t.size - 1) / (t[-1] - t[0])
    rate = (grid.size - 1) / (grid[-1] - grid[0])
    bad = np.isnan(y)
    if rate < 0.99 * mean and not bad.all():
        # filter on the record's own (mean) rate, with the NaNs bridged for the filter only
        fine = t[0] + np.arange(int(round((t[-1] - t[0]) * mean)) + 1) / mean
        fill = np.interp(fine, t[~bad], y[~bad])
        sos = signal.butter(8, 0.8 * rate / 2, fs=mean, output="sos")
        smooth = np.interp(grid, fine, signal.sosfiltfilt(sos, fill))
        # a grid point within one new interval of a NaN sample stays NaN
        near = np.zeros(grid.size, bool)
        for a, b in _nan_runs(bad):
            near |= (grid >= t[a] - 1.0 / rate) & (grid <= t[b - 1] + 1.0 / rate)
        out = np.where(near, np.nan, smooth)
    else:
        out = np.interp(grid, t, y)  # NaN where a neighbouring sample is NaN
    if gaps:
        steps = np.diff(t)
        k = np.clip(np.searchsorted(t, grid, "right") - 1, 0, t.size - 2)
        inside = (grid > t[k]) & (grid < t[k + 1])
        out[(steps > _GAP_FACTOR * np.median(steps))[k] & inside] = np.nan
    return out


NOISE_DIFFERENCE = np.array([1.0, -4.0, 6.0, -4.0, 1.0])  # fourth difference: white noise of std s -> std sqrt(70) s
MAD_TO_STD = 1.4826  # std / median absolute deviation of a normal distribution


def noise_level(y: np.ndarray) -> float:
    """White-noise standard deviation of samples y (NaN left out): the robust spread of their fourth differences.

    A smooth signal's fourth difference is (2 pi f dt)^4 of it (1e-2 at a twentieth of the
    sampling rate), white noise's sqrt(70) times the noise: MAD / sqrt(70) estimates it.
    """
    d = np.convolve(np.asarray(y, dtype=float), NOISE_DIFFERENCE, mode="valid")
    d = d[np.isfinite(d)]
    if d.size < 10:
        return float("nan")
    return float(MAD_TO_STD * np.median(np.abs(d - np.median(d))) / np.sqrt(70.0))
