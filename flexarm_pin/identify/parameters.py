"""The fitted parameters of an identification: dotted keys -> bounded coordinates, and the arm they give.

identify config's ``[[parameter]]`` / ``[parameters]`` -> (this module) ``FitParameter``s -> ``arm_with``: the start
arm with fitted values set (``identify.problem`` calls it at every evaluation)

The keys are those of sweeps (``sweep.study.parse_key`` / ``check_key``): ``arm.links[i].X`` (1-based),
``arm.links.X`` (one value shared by every link it applies to: EI and damping by the flexible links only,
the drive's stiffness and damping by the compliant drives only), ``arm.links[i].end_body.mass`` /
``inertia``, ``arm.links[i].viscous_modulus`` (the material damping C_v, c = C_v J / eta, J the arm
file's second_moment), ``arm.payload.mass`` / ``inertia`` / ``offset`` (two coordinates, along and
across) and ``arm.gravity.magnitude`` or ``.tilt`` with ``.angle`` (a tilted base's in-plane gravity:
these and ``viscous_modulus`` in ``identify.arm_keys``).  ``bounded`` reads a fitted value's
{start, bounds, log}; positive ones (lower bound above zero) are fitted in log scale.  A bad key or
value is a ``ConfigError`` naming it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from flexarm_pin.config.arm_file import DAMPING_KEYS, DRIVE_KEYS, RIGID_EXCLUDED, arm_from_dict, arm_to_dict
from flexarm_pin.core.checks import check_keys, read_number, read_pair
from flexarm_pin.errors import ConfigError
from flexarm_pin.identify.arm_keys import check_gravity, gravity_from, gravity_start, second_moment, viscous_start
from flexarm_pin.model.params import ArmParams
from flexarm_pin.studies.sweep.study import apply_values, check_key, parse_key

PARAMETER_KEYS = {"key", "bounds", "start", "log"}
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


@dataclass(frozen=True)
class FitParameter:
    """One fitted coordinate: a dotted key, its start and bounds (physical units), and its scale."""

    key: str  # e.g. "arm.links[2].EI", "arm.links.damping", "arm.payload.offset[1]", "sensors.tip_x.gain"
    start: float
    lower: float
    upper: float
    log: bool  # fitted as ln(value) (lower > 0 by construction)


def bounded(table: Any, where: str, default_start: float | None) -> tuple[float, float, float, bool]:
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


def arm_parameters(d: dict, start: ArmParams, arm_tables: list[dict] | None = None) -> list[FitParameter]:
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
            s, lower, upper, log = bounded(rest, where, end_body)
            out.append(FitParameter(key, s, lower, upper, log))
            continue
        if key == "arm.gravity" or key.startswith("arm.gravity."):
            s, lower, upper, log = bounded(rest, where, gravity_start(key, start, where))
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
        s, lower, upper, log = bounded(rest, where, value)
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
        lo, hi, s0, _ = bounded({"bounds": pair, "start": s, "log": False}, f"{where}[{k}]", s)
        out.append(FitParameter(f"arm.payload.offset[{k}]", s0, lo, hi, False))
    return out


def arm_with(start: ArmParams, values: Mapping[str, float], *, second_moments: tuple[float | None, ...] = ()) -> ArmParams:
    """The start arm with fitted arm coordinates set (keys of ``FitParameter``); a ConfigError names a bad value.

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
