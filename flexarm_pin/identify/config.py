"""The identification config (TOML) -> ``IdentifySpec``: start arm, records, sensor models, parameters, windows.

identify config -> (this module) IdentifySpec -> identify.IdentifyProblem -> fit -> identified arm

Strict like every config (``config``): an unknown key, a wrong type, a window a record does
not cover, a missing file is a ``ValueError`` naming it.  The parameters are dotted keys as
in sweeps (``sweep.study.parse_key`` / ``check_key``): ``arm.links[i].X`` (1-based),
``arm.links.X`` (one value shared by every link it applies to: EI and damping by the
flexible links only), ``arm.links[i].end_body.mass`` / ``inertia`` (of an end body the start
arm gives link i), ``arm.payload.mass`` / ``inertia`` / ``offset`` (a pair: two fitted
coordinates, along and across), ``arm.gravity.*`` and ``arm.links[i].viscous_modulus``
(``identify.arm_keys``) and ``sensors.<signal>.gain`` / ``bias`` / ``cutoff_hz`` / ``delay``
(written in the ``[sensors.<signal>]`` table as ``{start = .., bounds = [lo, hi]}``).
Positive ones (lower bound above zero) are fitted in log scale.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from flexarm_pin.config.files import (
    DAMPING_KEYS,
    DRIVE_KEYS,
    RIGID_EXCLUDED,
    arm_from_dict,
    arm_to_dict,
    read_arm_file,
    read_toml,
    with_segments,
)
from flexarm_pin.core.checks import check_keys, read_number, read_pair
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.arm_keys import check_gravity, gravity_from, gravity_start, second_moment, viscous_start
from flexarm_pin.identify.records import Record, load_record, window_slice
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.stepping import Fixed
from flexarm_pin.studies.sweep.study import apply_values, check_key, parse_key

TOP_KEYS = {"arm", "record", "sensors", "parameter", "parameters", "fit_window", "validation_window", "simulation", "fit"}
RECORD_KEYS = {"file", "inputs", "bias_window", "rate_hz", "fit_window", "validation_window"}
SENSOR_KEYS = {"gain", "bias", "filter_order", "cutoff_hz", "damping_ratio", "noise", "delay"}
SENSOR_FITTABLE = {"gain": 1.0, "bias": 0.0, "cutoff_hz": None, "delay": 0.0}  # key -> start when not given
PARAMETER_KEYS = {"key", "bounds", "start", "log"}
SIMULATION_KEYS = {"dt", "order", "segments"}
FIT_KEYS = {"max_evaluations", "tolerance", "prefit", "workers"}
INPUTS = ("motor_angles", "torques")
PREFITS = ("modal", "none")
FITTABLE_LINK_KEYS = (
    "length",
    "mass",
    "EI",
    "damping",
    "damping_ratio",
    "hub_mass",
    "hub_inertia",
    "drive_stiffness",
    "drive_damping",
    "viscous_modulus",
)
FITTABLE_PAYLOAD_KEYS = ("mass", "inertia", "offset")
FITTABLE_END_BODY_KEYS = ("mass", "inertia")  # arm.links[i].end_body.<key>
FIT_DT = 5e-4  # s, default fixed step of the fit's simulations (BDF2); 1 ms moved EI by 1-2 standard errors on the test rigs
FIT_EVALUATIONS = 60  # default budget of residual evaluations (Jacobian columns not counted)
FIT_TOLERANCE = 1e-8  # default relative decrease of the cost at which the fit stops (scipy ftol)
_SIGNAL = re.compile(
    r"^(root_moment_[1-9]\d*|deflection_[1-9]\d*|drive_torque_[1-9]\d*|drive_deflection_[1-9]\d*|tip_[xy]|tip_acceleration_[xy])$"
)


@dataclass(frozen=True)
class FitParameter:
    """One fitted coordinate: a dotted key, its start and bounds (physical units), and its scale."""

    key: str  # e.g. "arm.links[2].EI", "arm.links.damping", "arm.payload.offset[1]", "sensors.tip_x.gain"
    start: float
    lower: float
    upper: float
    log: bool  # fitted as ln(value) (lower > 0 by construction)


@dataclass(frozen=True, eq=False)
class RecordInput:
    """A measured record as the fit uses it: the record, its input kind, its windows (s, record time)."""

    record: Record
    inputs: str  # "motor_angles" | "torques"
    fit_window: tuple[float, float]
    validation_window: tuple[float, float] | None
    bias_window: tuple[float, float] | None = None  # the fitted signals' mean over it removed, from the model's too

    @property
    def windows(self) -> list[tuple[float, float]]:
        """The record's windows the fit simulates (fit, validation, bias)."""
        return [w for w in (self.fit_window, self.validation_window, self.bias_window) if w is not None]


@dataclass(frozen=True, eq=False)
class IdentifySpec:
    """An identification config, resolved and checked."""

    start: ArmParams  # the start arm (segments overridden by [simulation] segments)
    records: tuple[RecordInput, ...]
    sensors: Mapping[str, SensorModel]  # fitted signal -> sensor model at its start values
    noise: Mapping[str, float]  # fitted signal -> given noise level (signal units); absent: estimated
    parameters: tuple[FitParameter, ...]
    stepping: Fixed  # of the fit's simulations
    max_evaluations: int = FIT_EVALUATIONS
    tolerance: float = FIT_TOLERANCE
    prefit: str = "modal"
    workers: int = 2
    source: str = ""  # the config file's text
    arm_note: str | None = None  # config.ArmFile.note of the start arm's file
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
    """A config dict -> IdentifySpec, or a one-line ValueError naming the bad key."""
    check_keys(d, TOP_KEYS, "config")
    if not isinstance(d.get("arm"), str):
        raise ConfigError("config.arm must name the arm file with the start values (a string)")
    arm_file = read_arm_file(base / d["arm"])
    start = arm_file.arm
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
        stepping = Fixed(dt, order)
    except ValueError as e:
        raise ConfigError(str(e).replace("Fixed.", "simulation.")) from e

    sensors_d = check_keys(d.get("sensors", {}), set(d.get("sensors", {})), "sensors")
    if not sensors_d:
        raise ConfigError("config: name the signals to fit, one [sensors.<signal>] table each (an empty one: an ideal sensor)")
    sensors, noise, sensor_parameters = {}, {}, []
    for name, table in sensors_d.items():
        sensors[name], given_noise, params = _sensor(name, table)
        if given_noise is not None:
            noise[name] = given_noise
        sensor_parameters += params

    fit_window = _window(d["fit_window"], "fit_window") if "fit_window" in d else None
    validation_window = _window(d["validation_window"], "validation_window") if "validation_window" in d else None
    records_d = d.get("record")
    if not isinstance(records_d, list) or not records_d:
        raise ConfigError("config: give at least one measured record ([[record]] with file = ...)")
    records = tuple(
        _record(r, f"record[{i}]", base, start, set(sensors), fit_window, validation_window)
        for i, r in enumerate(records_d, start=1)
    )
    for name in sensors:
        if not any(name in r.record.signals for r in records):
            raise ConfigError(f"sensors.{name}: no record holds the signal {name}")

    arm_tables = read_toml(base / d["arm"]).get("links") or [{}] * start.n_links  # checked by read_arm_file
    second_moments = tuple(float(t["second_moment"]) if "second_moment" in t else None for t in arm_tables)
    arm_parameters = _arm_parameters(d, start, arm_tables)
    parameters = tuple(arm_parameters + sensor_parameters)
    if not parameters:
        raise ConfigError("config: give at least one parameter to fit ([[parameter]] or [parameters])")
    keys = [p.key for p in parameters]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"parameter {next(k for k in keys if keys.count(k) > 1)} is given twice")

    fit = check_keys(d.get("fit", {}), FIT_KEYS, "fit")
    prefit = fit.get("prefit", "modal")
    if prefit not in PREFITS:
        raise ConfigError(f"fit.prefit must be one of {PREFITS}, got {prefit!r}")
    tolerance = read_number(fit, "tolerance", "fit") if "tolerance" in fit else FIT_TOLERANCE
    if not (math.isfinite(tolerance) and tolerance > 0):
        raise ConfigError(f"fit.tolerance must be positive, got {tolerance!r}")
    return IdentifySpec(
        start=start,
        records=records,
        sensors=sensors,
        noise=noise,
        parameters=parameters,
        stepping=stepping,
        max_evaluations=_integer(fit, "max_evaluations", "fit", 1) if "max_evaluations" in fit else FIT_EVALUATIONS,
        tolerance=tolerance,
        prefit=prefit,
        workers=_integer(fit, "workers", "fit", 0, 2) if "workers" in fit else 2,
        source=source,
        arm_note=arm_file.note(),
        second_moments=second_moments,
    )


def _per_link(seg: list[int], arm: ArmParams) -> list[int]:
    if len(seg) == 1:
        return seg * arm.n_links
    if len(seg) != arm.n_links:
        raise ConfigError(f"simulation.segments gives {len(seg)} values for {arm.n_links} links")
    return seg


def _bounded(table: Any, where: str, default_start: float | None) -> tuple[float, float, float, bool]:
    """A fitted value's table {start, bounds, log} -> (start, lower, upper, log)."""
    check_keys(table, {"start", "bounds", "log"}, where)
    if "bounds" not in table:
        raise ConfigError(f"{where}: a fitted value needs bounds = [lower, upper]")
    lower, upper = read_pair(table, "bounds", where)
    if not lower < upper:
        raise ConfigError(f"{where}.bounds must have lower < upper, got {table['bounds']!r}")
    start = read_number(table, "start", where) if "start" in table else default_start
    if start is None:
        raise ConfigError(f"{where}: give its start value (start = ...)")
    if not (math.isfinite(start) and lower <= start <= upper):
        raise ConfigError(f"{where}: the start value {start!r} lies outside its bounds [{lower:g}, {upper:g}]")
    log = table.get("log", lower > 0)
    if not isinstance(log, bool):
        raise ConfigError(f"{where}.log must be true or false")
    if log and lower <= 0:
        raise ConfigError(f"{where}: log = true needs a positive lower bound")
    return start, lower, upper, log


def _sensor(name: str, table: Any) -> tuple[SensorModel, float | None, list[FitParameter]]:
    where = f"sensors.{name}"
    if _SIGNAL.match(name) is None:
        raise ConfigError(
            f"{where}: unknown signal {name!r} (root_moment_<i>, deflection_<i>, drive_torque_<i>, tip_x, tip_y, "
            "tip_acceleration_x, tip_acceleration_y, drive_deflection_<i>)"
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
            start, lower, upper, log = _bounded(table[key], f"{where}.{key}", default)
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


def _record(r: Any, where: str, base: Path, arm: ArmParams, signals: set[str], fit_window, validation_window) -> RecordInput:
    check_keys(r, RECORD_KEYS, where)
    if not isinstance(r.get("file"), str):
        raise ConfigError(f"{where}.file must name the record's CSV file (a string)")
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
        record = load_record(base / r["file"], n_motors=arm.n_links, rate_hz=rate, bias_window=bias_window, bias_signals=present)
    given = record.motor_angles if inputs == "motor_angles" else record.torques
    if given is None:
        column = "theta_<i>" if inputs == "motor_angles" else "tau_<i>"
        raise ConfigError(f"{where}: inputs = {inputs!r}, but {record.path} has no {column} columns")
    if given.shape[1] != arm.n_links:
        raise ConfigError(f"{where}: {record.path} gives {inputs} of {given.shape[1]} motors, the arm has {arm.n_links}")
    fit_w = _window(r["fit_window"], f"{where}.fit_window") if "fit_window" in r else fit_window
    val_w = _window(r["validation_window"], f"{where}.validation_window") if "validation_window" in r else validation_window
    if fit_w is None:
        raise ConfigError(f"{where}: no fit window (give fit_window = [t0, t1] at the top or in the record)")
    window_slice(record, fit_w, what=f"{where} fit_window")
    if val_w is not None:
        window_slice(record, val_w, what=f"{where} validation_window")
    if not any(name in record.signals for name in signals):
        raise ConfigError(f"{where}: {record.path} holds none of the fitted signals ({', '.join(sorted(signals))})")
    return RecordInput(record, inputs, fit_w, val_w, bias_window)


def _arm_parameters(d: dict, start: ArmParams, arm_tables: list[dict] | None = None) -> list[FitParameter]:
    """The [[parameter]] array or the [parameters] table -> fitted arm coordinates (``arm_tables``: the
    arm file's [[links]] tables, for the keys ArmParams does not keep: second_moment, viscous_modulus)."""
    if "parameter" in d and "parameters" in d:
        raise ConfigError("config: give [[parameter]] or [parameters], not both")
    if "parameters" in d:
        table = check_keys(d["parameters"], set(d["parameters"]), "parameters")
        items = [(f"parameters.{k}", {"key": k, **(v if isinstance(v, dict) else {"bounds": v})}) for k, v in table.items()]
    else:
        entries = d.get("parameter", [])
        if not isinstance(entries, list):
            raise ConfigError("parameter must be an array of tables ([[parameter]])")
        items = [(f"parameter[{i}]", e) for i, e in enumerate(entries, start=1)]
    base = {"arm": arm_to_dict(start)}
    out = []
    for where, entry in items:
        check_keys(entry, PARAMETER_KEYS, where)
        key = entry.get("key")
        if not isinstance(key, str):
            raise ConfigError(f"{where}.key must be a dotted key such as arm.links[2].EI")
        if key.startswith("sensors."):
            raise ConfigError(f"{where}: fit a sensor's gain, bias or cutoff_hz in its [sensors.<signal>] table")
        where = f"{where} ({key})"
        rest = {k: v for k, v in entry.items() if k != "key"}
        end_body = _end_body_key(key, start, where)
        if end_body is not None:
            s, lower, upper, log = _bounded(rest, where, end_body)
            out.append(FitParameter(key, s, lower, upper, log))
            continue
        if key == "arm.gravity" or key.startswith("arm.gravity."):
            s, lower, upper, log = _bounded(rest, where, gravity_start(key, start, where))
            out.append(FitParameter(key, s, lower, upper, log))
            continue
        try:
            check_key(key, "simulate", base)
            parts = parse_key(key)
        except ValueError as e:
            raise ConfigError(str(e).replace(f"parameters.{key}", where)) from e
        if parts[0][0] != "arm" or parts[1][0] not in ("links", "payload"):
            raise ConfigError(f"{where}: only arm.links[i].<key>, arm.links.<key> and arm.payload.<key> can be fitted")
        leaf = parts[2][0]
        allowed = FITTABLE_LINK_KEYS if parts[1][0] == "links" else FITTABLE_PAYLOAD_KEYS
        if leaf not in allowed:
            raise ConfigError(f"{where}: {leaf} cannot be fitted (fittable: {', '.join(allowed)})")
        value = _start_value(start, parts, where, arm_tables or [])
        if leaf == "offset":
            out += _offset_coordinates(rest, value, where)
            continue
        s, lower, upper, log = _bounded(rest, where, value)
        out.append(FitParameter(key, s, lower, upper, log))
    check_gravity([(p.key, p.lower, p.upper) for p in out], start)
    return out


def _end_body_key(key: str, start: ArmParams, where: str) -> float | None:
    """The start value of an ``arm.links[i].end_body.<mass|inertia>`` key, None for any other key."""
    try:
        parts = parse_key(key)
    except ValueError:
        return None  # check_key names it
    if len(parts) < 3 or parts[:1] != [("arm", None)] or parts[1][0] != "links" or parts[2][0] != "end_body":
        return None
    i = parts[1][1]
    if i is None or len(parts) != 4 or parts[2][1] is not None or parts[3][1] is not None:
        raise ConfigError(f"{where}: an end body's value is fitted per link, as arm.links[i].end_body.mass or .inertia")
    if not 1 <= i <= start.n_links:
        raise ConfigError(f"{where}: the start arm has links [1] to [{start.n_links}]")
    leaf = parts[3][0]
    if leaf not in FITTABLE_END_BODY_KEYS:
        raise ConfigError(f"{where}: end_body.{leaf} cannot be fitted (fittable: {', '.join(FITTABLE_END_BODY_KEYS)})")
    body = start.links[i - 1].end_body
    if body is None:
        raise ConfigError(f"{where}: link {i} of the start arm has no end_body (give it one in the arm file, with start values)")
    return float(getattr(body, leaf))


def tied_links(arm: ArmParams, key: str) -> list[int]:
    """1-based links that ``arm.links.X`` or ``arm.links[i].X`` sets (EI and damping: the flexible ones only;
    drive_stiffness and drive_damping: the compliant drives only)."""
    parts = parse_key(key)
    leaf, i = parts[2][0], parts[1][1]
    links = range(1, arm.n_links + 1) if i is None else [i]
    return [
        j
        for j in links
        if not (arm.links[j - 1].rigid and leaf in RIGID_EXCLUDED)
        and not (leaf in DRIVE_KEYS and not arm.links[j - 1].compliant_drive)
    ]


def _start_value(arm: ArmParams, parts, where: str, arm_tables: list[dict]):
    leaf = parts[2][0]
    if parts[1][0] == "payload":
        return getattr(arm.payload, leaf)
    key = ".".join(f"{n}[{i}]" if i is not None else n for n, i in parts)
    links = tied_links(arm, key)
    if not links and leaf in DRIVE_KEYS:
        raise ConfigError(
            f"{where}: {leaf} needs a compliant drive in the start arm (give the link drive_stiffness, the start value)"
        )
    if not links:
        raise ConfigError(f"{where}: {leaf} does not apply to a rigid link")
    if leaf == "damping_ratio":
        # a start arm given by damping starts from the ratio that damping gives
        values = {arm.links[j - 1].clamped_free_damping_ratio for j in links}
    elif leaf == "viscous_modulus":
        # the arm file's C_v, else C_v = c eta / J: the material damping that gives its coefficient at its rod count
        values = {viscous_start(arm, arm_tables, j, where) for j in links}
    else:
        values = {getattr(arm.links[j - 1], leaf) for j in links}
    if len(values) > 1:
        raise ConfigError(f"{where}: the links differ in {leaf} ({sorted(values)}): fit them one by one (arm.links[i].{leaf})")
    return values.pop()


def _offset_coordinates(rest: dict, value: tuple[float, float], where: str) -> list[FitParameter]:
    """``arm.payload.offset`` -> two linear coordinates ``arm.payload.offset[1]`` (along), ``[2]`` (across)."""
    check_keys(rest, {"bounds", "start"}, where)
    if "bounds" not in rest:
        raise ConfigError(f"{where}: needs bounds = [lower, upper] (m, for both components) or [[lo1, hi1], [lo2, hi2]]")
    b = rest["bounds"]
    pairs = b if isinstance(b, list) and len(b) == 2 and all(isinstance(x, list) for x in b) else [b, b]
    start = read_pair(rest, "start", where) if "start" in rest else value
    out = []
    for k, (pair, s) in enumerate(zip(pairs, start, strict=True), start=1):
        lo, hi, s0, _ = _bounded({"bounds": pair, "start": s, "log": False}, f"{where}[{k}]", s)
        out.append(FitParameter(f"arm.payload.offset[{k}]", s0, lo, hi, False))
    return out


def arm_with(start: ArmParams, values: Mapping[str, float], *, second_moments: tuple[float | None, ...] = ()) -> ArmParams:
    """The start arm with fitted arm coordinates set (keys of ``FitParameter``); a ValueError names a bad value.

    ``arm.links.X`` sets the links ``tied_links`` names, ``arm.payload.offset[k]`` one component of the offset,
    ``arm.links[i].end_body.X`` one value of link i's end body, ``arm.gravity.X`` the gravity (``gravity_from``),
    ``arm.links[i].viscous_modulus`` the damping C_v J / eta with J from ``second_moments`` (m^4, per link).
    """
    offset = list(start.payload.offset)
    scenario_values: dict[str, Any] = {}
    end_bodies: dict[tuple[int, str], float] = {}
    for key, value in values.items():
        if key.startswith("arm.gravity."):
            continue  # gravity_from below
        parts = parse_key(key)
        if parts[1][0] == "links" and parts[2][0] == "viscous_modulus":
            for link in tied_links(start, key):
                eta = start.links[link - 1].rod_length
                c = float(value) * second_moment(second_moments, link, f"parameter {key}") / eta
                scenario_values[f"arm.links[{link}].damping"] = c
        elif len(parts) == 4 and parts[2][0] == "end_body":
            end_bodies[(int(parts[1][1] or 0), parts[3][0])] = float(value)
        elif parts[1][0] == "payload" and parts[2][0] == "offset":
            offset[int(parts[2][1] or 1) - 1] = float(value)
        elif parts[1][0] == "payload":
            scenario_values[key] = float(value)
        else:
            scenario_values.update({f"arm.links[{j}].{parts[2][0]}": float(value) for j in tied_links(start, key)})
    scenario_values["arm.payload.offset"] = offset
    base = arm_to_dict(start)
    for key in scenario_values:
        parts = parse_key(key)
        j = parts[1][1]  # set: scenario_values names each link
        if parts[1][0] == "links" and parts[2][0] in DAMPING_KEYS and j is not None:
            # the fitted form of the damping replaces the start arm's (damping or damping_ratio)
            for other in DAMPING_KEYS:
                if other != parts[2][0]:
                    base["links"][j - 1].pop(other, None)
    d = apply_values({"arm": base}, scenario_values)["arm"]
    for (i, leaf), value in end_bodies.items():
        d["links"][i - 1]["end_body"][leaf] = value
    gravity = gravity_from(start.gravity, values)
    if gravity is not None:
        d["gravity"] = list(gravity)
    return arm_from_dict(d)
