"""The identification config (TOML) -> ``IdentifySpec``: start arm, records, sensor models, parameters, windows.

identify config -> (this module) IdentifySpec -> identify.IdentifyProblem -> fit -> identified arm

Strict like every config (``config``): an unknown key, a wrong type, a window a record does
not cover, a missing file is a ``ConfigError`` naming it.  The parameters (``identify.parameters``) are dotted keys as
in sweeps (``sweep.study.parse_key`` / ``check_key``): ``arm.links[i].X`` (1-based),
``arm.links.X`` (one value shared by every link it applies to: EI and damping by the
flexible links only), ``arm.links[i].end_body.mass`` / ``inertia`` (of an end body the start
arm gives link i), ``arm.payload.mass`` / ``inertia`` / ``offset`` (a pair: two fitted
coordinates, along and across), ``arm.gravity.magnitude`` or ``arm.gravity.tilt`` with
``arm.gravity.angle`` (the in-plane gravity of a tilted base, ``gravity_from``),
``arm.links[i].viscous_modulus`` (the material damping C_v, c = C_v J / eta, with the second
moment J the arm file gives) and ``sensors.<signal>.gain`` / ``bias`` / ``cutoff_hz`` / ``delay``
(written in the ``[sensors.<signal>]`` table as ``{start = .., bounds = [lo, hi]}``).
Positive ones (lower bound above zero) are fitted in log scale.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

from flexarm_pin.config.arm_file import (
    SENSOR_MODEL_KIND,
    read_arm_file,
    read_toml,
    with_segments,
)
from flexarm_pin.core.checks import check_keys, read_number
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.parameters import FitParameter, arm_parameters, bounded
from flexarm_pin.identify.records import Record, load_record, window_slice
from flexarm_pin.identify.sensor_model import SensorModel, sensor_models_from_dict
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.stepping import Fixed

TOP_KEYS = {"arm", "record", "sensors", "parameter", "parameters", "fit_window", "validation_window", "simulation", "fit"}
RECORD_KEYS = {"file", "inputs", "bias_window", "rate_hz", "fit_window", "validation_window", "role", "filtered"}
SENSOR_KEYS = {"gain", "bias", "filter_order", "cutoff_hz", "damping_ratio", "noise", "filtered", "unit", "delay"}
SENSOR_FITTABLE = {"gain": 1.0, "bias": 0.0, "cutoff_hz": None, "delay": 0.0}  # key -> start when not given
SIMULATION_KEYS = {"dt", "order", "segments"}
FIT_KEYS = {
    "max_iterations",
    "max_evaluations",
    "tolerance",
    "prefit",
    "workers",
    "starts",
    "seed",
}  # max_evaluations: the former name
INPUTS = ("motor_angles", "torques")
ROLES = ("fit", "validation")  # a record fitted (over its fit window), or held out whole (simulated once, after the fit)
PREFITS = ("modal", "none")
FIT_DT = 5e-4  # s, default fixed step of the fit's simulations (BDF2); 1 ms moved EI by 1-2 standard errors on the test rigs
FIT_ITERATIONS = 60  # default budget of optimizer iterations (one Jacobian each: parameters + 1 simulations per record)
FIT_EVALUATIONS = FIT_ITERATIONS  # its former name, re-exported by the former module path
FIT_TOLERANCE = 1e-8  # default relative decrease of the cost at which the fit stops (scipy ftol)
_SIGNAL = re.compile(
    r"^(root_moment_[1-9]\d*|deflection_[1-9]\d*|drive_torque_[1-9]\d*|drive_deflection_[1-9]\d*|tip_angle_[1-9]\d*|tip_[xy]"
    r"|tip_acceleration_[xy]|sensor_[A-Za-z0-9_]+)$"
)


@dataclass(frozen=True, eq=False)
class RecordInput:
    """A measured record as the fit uses it: the record, its input kind, its windows (s, record time).

    A ``role = "fit"`` record has a fit window (and the bias window ends inside it: the fit uses
    nothing recorded after the fit window's end); a ``"validation"`` record has none: it is held
    out whole and simulated once, after the fit.
    """

    record: Record
    inputs: str  # "motor_angles" | "torques"
    fit_window: tuple[float, float] | None  # None: a held-out record (role "validation")
    validation_window: tuple[float, float] | None
    bias_window: tuple[float, float] | None = None  # the fitted signals' mean over it removed, from the model's too
    role: str = "fit"  # "fit" | "validation"
    filtered: bool = False  # its signals passed an (analogue) filter: no fourth-difference noise estimate

    @property
    def windows(self) -> list[tuple[float, float]]:
        """The record's windows (fit, validation, bias)."""
        return [w for w in (self.fit_window, self.validation_window, self.bias_window) if w is not None]

    @property
    def fit_end(self) -> float | None:
        """s, record time: the end of what the fit's runs simulate (the fit window's end), None for a held-out record."""
        return None if self.fit_window is None else self.fit_window[1]

    @property
    def end(self) -> float:
        """s, record time: the end of the last window, where the runs after the fit stop."""
        return max(w[1] for w in self.windows)


@dataclass(frozen=True, eq=False)
class IdentifySpec:
    """An identification config, resolved and checked."""

    start: ArmParams  # the start arm (segments overridden by [simulation] segments)
    records: tuple[RecordInput, ...]
    sensors: Mapping[str, SensorModel]  # fitted signal -> sensor model at its start values
    noise: Mapping[str, float]  # fitted signal -> given noise level (signal units); absent: estimated
    parameters: tuple[FitParameter, ...]
    stepping: Fixed  # of the fit's simulations
    max_iterations: int = FIT_ITERATIONS
    tolerance: float = FIT_TOLERANCE
    prefit: str = "modal"
    workers: int = 2
    starts: int = 1  # local fits: the (pre-fit) start and starts - 1 Latin-hypercube points within the bounds
    seed: int = 0  # of the Latin hypercube
    source: str = ""  # the config file's text
    arm_note: str | None = None  # config.ArmFile.note of the start arm's file
    notes: tuple[str, ...] = ()  # ``note:`` lines for stderr (a former key name read)
    filtered: frozenset[str] = frozenset()  # signals whose noise passed a filter (sensors.<signal>.filtered)
    units: Mapping[str, str] = field(default_factory=dict)  # signal -> the unit its sensor reads in (sensors.<signal>.unit)
    second_moments: tuple[float | None, ...] = ()  # m^4, per link: the arm file's second_moment (viscous_modulus)


def load_identify(path: str | Path) -> IdentifySpec:
    """Read and check an identification config (module docstring); paths are relative to its file."""
    path = Path(path)
    return identify_from_dict(read_toml(path), path.parent, source=path.read_text())


def _window(x: Any, where: str) -> tuple[float, float]:
    if not isinstance(x, list) or len(x) != 2 or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in x):
        raise ConfigError(f"{where} must be an array of two times [t0, t1] (s), got {x!r}")
    t0, t1 = float(x[0]), float(x[1])
    if not (math.isfinite(t0) and math.isfinite(t1) and t0 < t1):
        raise ConfigError(f"{where} must hold finite times with t0 < t1, got {x!r}")
    return t0, t1


def _integer(table: dict, key: str, where: str, low: int, high: int | None = None) -> int:
    x = table[key]
    if isinstance(x, bool) or not isinstance(x, int) or x < low or (high is not None and x > high):
        span = f"from {low} to {high}" if high is not None else f"of at least {low}"
        raise ConfigError(f"{where}.{key} must be an integer {span}, got {x!r}")
    return x


def identify_from_dict(d: dict, base: Path, *, source: str = "") -> IdentifySpec:
    """A config dict -> IdentifySpec, or a one-line ConfigError naming the bad key."""
    check_keys(d, TOP_KEYS, "config")
    if not isinstance(d.get("arm"), str):
        raise ConfigError("config.arm must name the arm file with the start values (a string)")
    arm_file = read_arm_file(base / d["arm"])
    start, stepping = _simulation(d, arm_file.arm)
    sensors, noise, sensor_parameters, filtered, units = _sensors(d, base)

    fit_window = _window(d["fit_window"], "fit_window") if "fit_window" in d else None
    validation_window = _window(d["validation_window"], "validation_window") if "validation_window" in d else None
    records_d = d.get("record")
    if not isinstance(records_d, list) or not records_d:
        raise ConfigError("config: give at least one measured record ([[record]] with file = ...)")
    records = tuple(
        _record(r, f"record[{i}]", base, start, set(sensors), fit_window, validation_window, units)
        for i, r in enumerate(records_d, start=1)
    )
    if not any(r.role == "fit" for r in records):
        raise ConfigError('config: every record has role = "validation": give at least one record to fit')
    for name in sensors:
        if not any(name in r.record.signals for r in records if r.role == "fit"):
            raise ConfigError(f'sensors.{name}: no fitted record (role = "fit") holds the signal {name}')

    arm_tables = read_toml(base / d["arm"]).get("links") or [{}] * start.n_links  # checked by read_arm_file
    second_moments = tuple(float(t["second_moment"]) if "second_moment" in t else None for t in arm_tables)
    fitted_arm = arm_parameters(d, start, arm_tables)
    parameters = tuple(fitted_arm + sensor_parameters)
    if not parameters:
        raise ConfigError("config: give at least one parameter to fit ([[parameter]] or [parameters])")
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"parameter {next(k for k in keys if keys.count(k) > 1)} is given twice")
    return IdentifySpec(
        start=start,
        records=records,
        sensors=sensors,
        noise=noise,
        parameters=parameters,
        stepping=stepping,
        source=source,
        arm_note=arm_file.note(),
        filtered=frozenset(filtered),
        units=MappingProxyType(units),
        second_moments=second_moments,
        **_fit_settings(d),
    )


def _simulation(d: dict, start: ArmParams) -> tuple[ArmParams, Fixed]:
    """[simulation] -> the start arm at the fit's segments, and the fit's fixed steps."""
    sim = check_keys(d.get("simulation", {}), SIMULATION_KEYS, "simulation")
    if "segments" in sim:
        seg = sim["segments"]
        seg = [seg] if isinstance(seg, int) and not isinstance(seg, bool) else seg
        if not isinstance(seg, list) or any(isinstance(n, bool) or not isinstance(n, int) for n in seg):
            raise ConfigError(f"simulation.segments must be an integer or an array of integers, got {sim['segments']!r}")
        start = with_segments(
            start, segments=[1 if link.rigid else n for link, n in zip(start.links, _per_link(seg, start), strict=True)]
        )
    dt = read_number(sim, "dt", "simulation") if "dt" in sim else FIT_DT
    order = _integer(sim, "order", "simulation", 1, 3) if "order" in sim else 2
    try:
        return start, Fixed(dt, order)
    except ValueError as e:
        raise ConfigError(str(e).replace("Fixed.", "simulation.")) from e


def _sensors(
    d: dict, base: Path
) -> tuple[dict[str, SensorModel], dict[str, float], list[FitParameter], set[str], dict[str, str]]:
    """[sensors.<signal>] -> sensor models, given noise levels, fitted sensor coordinates, filtered signals, units."""
    sensors_d = check_keys(d.get("sensors", {}), set(d.get("sensors", {})), "sensors")
    if not sensors_d:
        raise ConfigError("config: name the signals to fit, one [sensors.<signal>] table each (an empty one: an ideal sensor)")
    sensors, noise, sensor_parameters, filtered, units = {}, {}, [], set(), {}
    # an identified arm file's sensor models give the start of the config's tables of the same signals
    arm_toml = read_toml(base / d["arm"]) if str(d["arm"]).endswith(".toml") else {}
    fitted_before = sensor_models_from_dict(arm_toml.get("sensors"), "arm.sensors")
    for name, table in sensors_d.items():
        if isinstance(table, dict):
            if table.get("kind", SENSOR_MODEL_KIND) != SENSOR_MODEL_KIND:
                raise ConfigError(f'sensors.{name}.kind must be "{SENSOR_MODEL_KIND}" (or left out), got {table["kind"]!r}')
            table = {**fitted_before.get(name, {}), **{k: v for k, v in table.items() if k != "kind"}}
        if isinstance(table, dict) and _flag(table, "filtered", f"sensors.{name}"):
            filtered.add(name)
        if isinstance(table, dict) and "unit" in table:
            if not isinstance(table["unit"], str) or not table["unit"].strip():
                raise ConfigError(f"sensors.{name}.unit must name the unit the sensor reads in (a string), got {table['unit']!r}")
            units[name] = table["unit"]
        sensors[name], given_noise, params = _sensor(name, table)
        if given_noise is not None:
            noise[name] = given_noise
        sensor_parameters += params
    return sensors, noise, sensor_parameters, filtered, units


def _fit_settings(d: dict) -> dict[str, Any]:
    """[fit] -> IdentifySpec's fit settings (max_iterations, tolerance, prefit, workers, starts, seed, notes)."""
    fit = check_keys(d.get("fit", {}), FIT_KEYS, "fit")
    prefit = fit.get("prefit", "modal")
    if prefit not in PREFITS:
        raise ConfigError(f"fit.prefit must be one of {PREFITS}, got {prefit!r}")
    notes = []
    if "max_evaluations" in fit:
        if "max_iterations" in fit:
            raise ConfigError("fit: give max_iterations only (max_evaluations is its former name)")
        fit = {("max_iterations" if k == "max_evaluations" else k): v for k, v in fit.items()}
        notes.append(
            "note: fit.max_evaluations is read as fit.max_iterations (optimizer iterations); "
            "the old name goes in the next release"
        )
    tolerance = read_number(fit, "tolerance", "fit") if "tolerance" in fit else FIT_TOLERANCE
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ConfigError(f"fit.tolerance must be positive, got {tolerance!r}")
    return {
        "max_iterations": _integer(fit, "max_iterations", "fit", 1) if "max_iterations" in fit else FIT_ITERATIONS,
        "tolerance": tolerance,
        "prefit": prefit,
        "workers": _integer(fit, "workers", "fit", 0, 2) if "workers" in fit else 2,
        "starts": _integer(fit, "starts", "fit", 1, 100) if "starts" in fit else 1,
        "seed": _integer(fit, "seed", "fit", 0) if "seed" in fit else 0,
        "notes": tuple(notes),
    }


def _flag(table: dict, key: str, where: str) -> bool:
    x = table.get(key, False)
    if not isinstance(x, bool):
        raise ConfigError(f"{where}.{key} must be true or false, got {x!r}")
    return x


def _per_link(seg: list[int], arm: ArmParams) -> list[int]:
    if len(seg) == 1:
        return seg * arm.n_links
    if len(seg) != arm.n_links:
        raise ConfigError(f"simulation.segments gives {len(seg)} values for {arm.n_links} links")
    return seg


def _sensor(name: str, table: Any) -> tuple[SensorModel, float | None, list[FitParameter]]:
    where = f"sensors.{name}"
    if _SIGNAL.match(name) is None:
        raise ConfigError(
            f"{where}: unknown signal {name!r} (root_moment_<i>, deflection_<i>, drive_torque_<i>, tip_angle_<i>, "
            "tip_x, tip_y, tip_acceleration_x, tip_acceleration_y, drive_deflection_<i>, sensor_<name>)"
        )
    check_keys(table, SENSOR_KEYS, where)
    kw: dict[str, Any] = {}
    params = []
    for key in ("filter_order",):
        if key in table:
            kw[key] = _integer(table, key, where, 0, 2)
    if "damping_ratio" in table:
        kw["damping_ratio"] = read_number(table, "damping_ratio", where)
    for key, default in SENSOR_FITTABLE.items():
        if key not in table:
            continue
        if isinstance(table[key], dict):
            start, lower, upper, log = bounded(table[key], f"{where}.{key}", default)
            params.append(FitParameter(f"{where}.{key}", start, lower, upper, log))
            kw[key] = start
        else:
            kw[key] = read_number(table, key, where)
    if kw.get("filter_order", 0) > 0 and kw.get("cutoff_hz") is None:
        raise ConfigError(f"{where}: filter_order = {kw['filter_order']} needs cutoff_hz")
    noise = None
    if "noise" in table:
        noise = read_number(table, "noise", where)
        if not (math.isfinite(noise) and noise > 0):
            raise ConfigError(f"{where}.noise must be a positive noise level in the signal's units, got {noise!r}")
    try:
        return SensorModel(**kw), noise, params
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: {e}") from e


def _record(
    r: Any, where: str, base: Path, arm: ArmParams, signals: set[str], fit_window, validation_window, units=None
) -> RecordInput:
    check_keys(r, RECORD_KEYS, where)
    if not isinstance(r.get("file"), str):
        raise ConfigError(f"{where}.file must name the record's CSV file (a string)")
    role = r.get("role", "fit")
    if role not in ROLES:
        raise ConfigError(f"{where}.role must be one of {ROLES}, got {role!r}")
    inputs = r.get("inputs", "motor_angles")
    if inputs not in INPUTS:
        raise ConfigError(f"{where}.inputs must be one of {INPUTS}, got {inputs!r}")
    bias_window = _window(r["bias_window"], f"{where}.bias_window") if "bias_window" in r else None
    rate = read_number(r, "rate_hz", where) if "rate_hz" in r else None
    if rate is not None and not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"{where}.rate_hz must be positive, got {rate!r}")
    record = load_record(base / r["file"], n_motors=arm.n_links, rate_hz=rate)
    if bias_window is not None:  # read again, the bias of the fitted signals it holds removed (and said so in its notes)
        present = sorted(s for s in signals if s in record.signals)
        record = load_record(
            base / r["file"], n_motors=arm.n_links, rate_hz=rate, bias_window=bias_window, bias_signals=present, units=units
        )
    given = record.motor_angles if inputs == "motor_angles" else record.torques
    if given is None:
        column = "theta_<i>" if inputs == "motor_angles" else "tau_<i>"
        raise ConfigError(f"{where}: inputs = {inputs!r}, but {record.path} has no {column} columns")
    if given.shape[1] != arm.n_links:
        raise ConfigError(f"{where}: {record.path} gives {inputs} of {given.shape[1]} motors, the arm has {arm.n_links}")
    fit_w = _window(r["fit_window"], f"{where}.fit_window") if "fit_window" in r else fit_window
    val_w = _window(r["validation_window"], f"{where}.validation_window") if "validation_window" in r else validation_window
    if role == "validation":  # held out whole: its own validation window, or all of it
        if "fit_window" in r:
            raise ConfigError(f'{where}.fit_window: a record with role = "validation" is not fitted')
        fit_w = None
        val_w = _window(r["validation_window"], f"{where}.validation_window") if "validation_window" in r else None
        val_w = val_w or (float(record.t[0]), float(record.t[-1]))
    elif fit_w is None:
        raise ConfigError(f"{where}: no fit window (give fit_window = [t0, t1] at the top or in the record)")
    else:
        window_slice(record, fit_w, what=f"{where} fit_window")
        if bias_window is not None and bias_window[1] > fit_w[1]:
            raise ConfigError(
                f"{where}.bias_window {bias_window[0]:g}-{bias_window[1]:g} s ends after the fit window "
                f"({fit_w[0]:g}-{fit_w[1]:g} s): the fit uses nothing recorded after the fit window's end"
            )
    if val_w is not None:
        window_slice(record, val_w, what=f"{where} validation_window")
    if not any(name in record.signals for name in signals):
        raise ConfigError(f"{where}: {record.path} holds none of the fitted signals ({', '.join(sorted(signals))})")
    return RecordInput(record, inputs, fit_w, val_w, bias_window, role, _flag(r, "filtered", where))
