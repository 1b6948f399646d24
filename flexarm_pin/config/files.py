"""TOML input: arm files and scenarios (docs/formats.md) -> parameter objects.

Strict: an unknown key, a wrong type or an invalid value is a ``ValueError``
whose message names it.  Paths inside a scenario are relative to its file.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from flexarm_pin.control.trajectories import KINDS
from flexarm_pin.model.instruments import check_instruments, instrument_to_table, instruments_from_dict
from flexarm_pin.model.params import ArmParams, EndBodyParams, LinkParams, PayloadParams, check_real
from flexarm_pin.model.torques import CoggingParams, Disturbances, FrictionParams
from flexarm_pin.model.urdf import UrdfText
from flexarm_pin.simulation.stepping import DEFAULT_DT, DEFAULT_TOL, MIN_STEP, ORDERS, Adaptive, Fixed, Stepping, check_times

LINK_KEYS = {
    "length",
    "segments",
    "mass",
    "EI",
    "youngs_modulus",
    "second_moment",
    "damping",
    "viscous_modulus",
    "damping_ratio",
    "hub_mass",
    "hub_inertia",
    "width",
    "thickness",
    "discretization",
    "rigid",
    "end_body",
}
RIGID_EXCLUDED = (
    "segments",
    "EI",
    "youngs_modulus",
    "second_moment",
    "damping",
    "viscous_modulus",
    "damping_ratio",
    "discretization",
)
DAMPING_KEYS = ("damping", "viscous_modulus", "damping_ratio")  # each gives a link's damping: at most one of them
PAYLOAD_KEYS = {"mass", "inertia", "offset"}
END_BODY_KEYS = {"mass", "inertia", "offset"}
END_BODY_REQUIRED = ("mass", "inertia")  # no paper value to fall back to: an end body states them
ARM_KEYS = frozenset({"links", "payload", "gravity", "sensors"})  # the top level of an arm file (and of a scenario's [arm])


def read_toml(path: str | Path) -> dict:
    path = Path(path)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError as e:
        raise ValueError(f"file not found: {path}") from e
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"malformed TOML in {path}: {e}") from e
    except OSError as e:
        raise ValueError(f"cannot read {path}: {e.strerror}") from e


def _check_keys(table: Any, allowed: set[str], where: str) -> dict:
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table")
    unknown = sorted(set(table) - allowed)
    if unknown:
        raise ValueError(f"unknown key {where}.{unknown[0]} (allowed: {', '.join(sorted(allowed))})")
    return table


def _number(table: dict, key: str, where: str) -> float:
    x = table[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)):
        raise ValueError(f"{where}.{key} must be a number, got {x!r}")
    return float(x)


def _pair(table: dict, key: str, where: str) -> tuple[float, float]:
    x = table[key]
    if not isinstance(x, list) or len(x) != 2 or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in x):
        raise ValueError(f"{where}.{key} must be an array of two numbers, got {x!r}")
    if not all(math.isfinite(a) for a in x):
        raise ValueError(f"{where}.{key} must be finite, got {x!r}")
    return (float(x[0]), float(x[1]))


def end_body_from_table(table: Any, where: str) -> EndBodyParams:
    """A link's ``end_body = {mass, inertia, offset}`` -> EndBodyParams; mass and inertia required."""
    _check_keys(table, END_BODY_KEYS, where)
    for key in END_BODY_REQUIRED:
        if key not in table:
            raise ValueError(f"{where}.{key} is missing (an end body gives its mass and inertia)")
    kw: dict[str, Any] = {key: _number(table, key, where) for key in END_BODY_REQUIRED}
    if "offset" in table:
        kw["offset"] = _pair(table, "offset", where)
    try:
        return EndBodyParams(**kw)
    except ValueError as e:
        raise ValueError(str(e).replace("end_body.", f"{where}.", 1)) from e


def link_from_table(table: dict, where: str) -> LinkParams:
    """One ``[[links]]`` table -> LinkParams (paper defaults for missing keys)."""
    _check_keys(table, LINK_KEYS, where)
    kw: dict[str, Any] = {}
    if "rigid" in table:
        if not isinstance(table["rigid"], bool):
            raise ValueError(f"{where}.rigid must be true or false")
        kw["rigid"] = table["rigid"]
        if kw["rigid"]:
            given = [k for k in RIGID_EXCLUDED if k in table]
            if given:
                raise ValueError(f"{where}.{given[0]} does not apply to a rigid link (rigid = true)")
    for key in ("length", "mass", "EI", "damping", "hub_mass", "hub_inertia", "width", "thickness"):
        if key in table:
            kw[key] = _number(table, key, where)
    if "segments" in table:
        n = table["segments"]
        if isinstance(n, bool) or not isinstance(n, int):
            raise ValueError(f"{where}.segments must be an integer, got {n!r}")
        kw["segments"] = n
    if "discretization" in table:
        if not isinstance(table["discretization"], str):
            raise ValueError(f"{where}.discretization must be a string")
        kw["discretization"] = table["discretization"]
    if "end_body" in table:
        kw["end_body"] = end_body_from_table(table["end_body"], f"{where}.end_body")
    material = {"youngs_modulus", "second_moment"} & table.keys()
    if material:
        if "EI" in table:
            raise ValueError(f"{where}: give EI or youngs_modulus and second_moment, not both")
        if material != {"youngs_modulus", "second_moment"}:
            raise ValueError(f"{where}: youngs_modulus and second_moment go together")
        kw["EI"] = _number(table, "youngs_modulus", where) * _number(table, "second_moment", where)
    damping_given = [k for k in DAMPING_KEYS if k in table]
    if len(damping_given) > 1:
        raise ValueError(f"{where}: give {damping_given[0]} or {damping_given[1]}, not both")
    if "damping_ratio" in table:
        kw["damping_ratio"] = _number(table, "damping_ratio", where)
    if "viscous_modulus" in table:
        # material damping C_v (Pa s): c = C_v J_l / eta (paper, after eq. 10)
        if "second_moment" not in table:
            raise ValueError(f"{where}.viscous_modulus needs second_moment")
        eta = kw.get("length", LinkParams.length) / kw.get("segments", LinkParams.segments)
        kw["damping"] = _number(table, "viscous_modulus", where) * _number(table, "second_moment", where) / eta
    try:
        return LinkParams(**kw)
    except ValueError as e:
        raise ValueError(str(e).replace("link.", f"{where}.", 1)) from e


SENSOR_MODEL_KIND = "sensor_model"  # a [sensors.<signal>] table of an identified arm: what a rig logs of a model signal


def instrument_tables(sensors: Any) -> Any:
    """An arm file's ``[sensors]`` without its sensor models (``kind = "sensor_model"``, read by identify and predict)."""
    if not isinstance(sensors, dict):
        return sensors  # instruments_from_dict names the problem
    return {k: t for k, t in sensors.items() if not (isinstance(t, dict) and t.get("kind") == SENSOR_MODEL_KIND)}


def arm_from_dict(d: dict, where: str = "arm") -> ArmParams:
    """An arm-file dict (``links``, ``payload``, ``gravity``, ``sensors``) -> ArmParams; empty means the paper's arm."""
    _check_keys(d, set(ARM_KEYS), where)
    links = d.get("links")
    if links is None:
        link_params = ArmParams().links
    else:
        if not isinstance(links, list) or not links:
            raise ValueError(f"{where}.links must be a non-empty array of tables ([[links]])")
        link_params = tuple(link_from_table(t, f"{where}.links[{i}]") for i, t in enumerate(links, start=1))
    payload = PayloadParams()
    if "payload" in d:
        p = _check_keys(d["payload"], PAYLOAD_KEYS, f"{where}.payload")
        try:
            kw: dict[str, Any] = {k: _number(p, k, f"{where}.payload") for k in p if k != "offset"}
            if "offset" in p:
                kw["offset"] = _pair(p, "offset", f"{where}.payload")
            payload = PayloadParams(**kw)
        except ValueError as e:
            raise ValueError(str(e).replace("payload.", f"{where}.payload.", 1)) from e
    gravity = _pair(d, "gravity", where) if "gravity" in d else None
    sensors = instruments_from_dict(instrument_tables(d["sensors"]), f"{where}.sensors") if "sensors" in d else ()
    check_instruments(sensors, link_params, f"{where}.sensors")
    return ArmParams(links=link_params, payload=payload, gravity=gravity, sensors=sensors)


def arm_to_dict(arm: ArmParams) -> dict:
    """ArmParams -> an arm-file dict (every key written out) that ``arm_from_dict`` reads back to the same arm."""
    links = []
    for link in arm.links:
        d = {f.name: getattr(link, f.name) for f in fields(link)}
        if link.rigid:
            d = {k: v for k, v in d.items() if k not in RIGID_EXCLUDED}
        # the damping is written as it was given: the ratio (damping derived from it) or the coefficient
        d.pop("damping" if link.damping_ratio is not None else "damping_ratio", None)
        body = d.pop("end_body")
        if body is not None:
            d["end_body"] = {"mass": body.mass, "inertia": body.inertia, "offset": list(body.offset)}
        links.append(d)
    payload = {f.name: getattr(arm.payload, f.name) for f in fields(arm.payload)}
    out: dict[str, Any] = {"links": links, "payload": {**payload, "offset": list(arm.payload.offset)}}
    if arm.gravity is not None:
        out["gravity"] = list(arm.gravity)
    if arm.sensors:
        out["sensors"] = {sensor.name: instrument_to_table(sensor) for sensor in arm.sensors}
    return out


def arm_to_toml(arm: ArmParams, *, header: str = "") -> str:
    """The arm file (TOML) of ``arm``, every key written out; ``header`` lines become comments on top."""

    def value(x) -> str:
        if isinstance(x, bool):
            return "true" if x else "false"
        if isinstance(x, str):
            return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
        if isinstance(x, (tuple, list)):
            return "[" + ", ".join(value(a) for a in x) + "]"
        if isinstance(x, dict):
            return "{ " + ", ".join(f"{k} = {value(v)}" for k, v in x.items()) + " }"
        return repr(float(x)) if isinstance(x, float) else str(int(x))

    d = arm_to_dict(arm)
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    if "gravity" in d:
        lines.append(f"gravity = {value(d['gravity'])}")
    for link in d["links"]:
        lines += ["", "[[links]]", *(f"{k} = {value(v)}" for k, v in link.items())]
    lines += ["", "[payload]", *(f"{k} = {value(v)}" for k, v in d["payload"].items())]
    for name, table in d.get("sensors", {}).items():
        lines += ["", f"[sensors.{name}]", *(f"{k} = {value(v)}" for k, v in table.items())]
    return "\n".join(lines).lstrip("\n") + "\n"


def is_arm_file(table: dict) -> bool:
    """Whether a TOML file's table is an arm file (keys of ``ARM_KEYS`` only) rather than a scenario."""
    return set(table) <= ARM_KEYS


# The keys that carry a rig's own values: absent, they take the paper's (LinkParams, PayloadParams).
# Not among them: width and thickness (visual only), discretization and rigid (choices of the model),
# payload.offset and gravity (absent: at the end of the last link, a horizontal plane), a link's
# end_body (absent: none, as in the paper; present, it must give its mass and inertia).
RIG_LINK_KEYS = ("length", "segments", "mass", "EI", "damping", "hub_mass", "hub_inertia")
RIG_PAYLOAD_KEYS = ("mass", "inertia")
GIVEN_AS = {"EI": ("EI", "youngs_modulus"), "damping": DAMPING_KEYS}  # a key, or what gives it


def defaulted_keys(d: dict) -> tuple[str, ...]:
    """The rig keys (``RIG_LINK_KEYS``, ``RIG_PAYLOAD_KEYS``) that an arm-file dict, as ``arm_from_dict``
    accepts it, leaves to the paper's values: ``links`` or ``payload`` when the whole table is absent,
    else ``links[i].key`` and ``payload.key``, in file order.  A rigid link has no segments, EI or damping."""
    out: list[str] = []
    links = d.get("links")
    if links is None:
        out.append("links")
    else:
        for i, table in enumerate(links, start=1):
            for key in RIG_LINK_KEYS:
                if table.get("rigid", False) and key in RIGID_EXCLUDED:
                    continue
                if not any(k in table for k in GIVEN_AS.get(key, (key,))):
                    out.append(f"links[{i}].{key}")
    if "payload" not in d:
        out.append("payload")
    else:
        out += [f"payload.{key}" for key in RIG_PAYLOAD_KEYS if key not in d["payload"]]
    return tuple(out)


@dataclass(frozen=True)
class ArmFile:
    """An arm file as read: its arm, and which of its rig keys took the paper's values."""

    arm: ArmParams
    path: Path | None  # None: no file, the paper's arm
    defaulted: tuple[str, ...]  # defaulted_keys of the file (every rig key for no file)
    sets_keys: bool  # the file sets any key (False for no file or an empty one: the paper's arm by design)

    def note(self) -> str | None:
        """One line for stderr naming the rig keys that fell back to the paper's values, or None when the
        file gives them all or sets nothing (the paper's arm asked for)."""
        if not self.sets_keys or not self.defaulted:
            return None
        keys = ", ".join(self.defaulted)
        return f"note: {self.path}: {keys} fell back to the paper's values (flexarm show {self.path} lists them)"


def read_arm_file(path: str | Path | None) -> ArmFile:
    """Read an arm TOML as ``load_arm`` does, recording the rig keys it leaves to the paper's values."""
    if path is None:
        return ArmFile(ArmParams(), None, defaulted_keys({}), sets_keys=False)
    d = read_toml(path)
    arm = arm_from_dict(d, where=Path(path).name)
    return ArmFile(arm, Path(path), defaulted_keys(d), sets_keys=bool(d))


def load_arm(path: str | Path | None) -> ArmParams:
    """Read an arm TOML; None means the paper's arm."""
    return read_arm_file(path).arm


def with_segments(arm: ArmParams, *, links: int | None = None, segments: list[int] | None = None) -> ArmParams:
    """Override the link count (repeating the last link) and rods per link (one value or one per link).

    A ValueError names the parameter (``links``, ``segments``, ``link.segments``).
    """
    ls = list(arm.links)
    if links is not None:
        if isinstance(links, bool) or not isinstance(links, int) or links < 1:
            raise ValueError(f"links must be an integer of at least 1, got {links!r}")
        ls = (ls + [ls[-1]] * links)[:links]
    if segments is not None:
        if len(segments) == 1:
            segments = segments * len(ls)
        if len(segments) != len(ls):
            raise ValueError(f"segments gives {len(segments)} values for {len(ls)} links")
        ls = [replace(link, segments=n) for link, n in zip(ls, segments, strict=True)]
    return ArmParams(links=tuple(ls), payload=arm.payload, gravity=arm.gravity)


FRICTION_KEYS = {
    "friction_stiffness": "stiffness",
    "static_torque": "static_torque",
    "coulomb_torque": "coulomb_torque",
    "stribeck_velocity": "stribeck_velocity",
}
COGGING_KEYS = {"cogging_amplitude": "amplitude", "cogging_poles": "poles", "cogging_coefficients": "coefficients"}


def disturbances_from_dict(d: dict, where: str = "disturbances") -> Disturbances:
    _check_keys(d, {"friction", "cogging"} | set(FRICTION_KEYS) | set(COGGING_KEYS), where)
    for flag in ("friction", "cogging"):
        if flag in d and not isinstance(d[flag], bool):
            raise ValueError(f"{where}.{flag} must be true or false")
    fkw = {}
    for key, name in FRICTION_KEYS.items():
        if key in d:
            fkw[name] = _number(d, key, where)
    ckw: dict[str, Any] = {}
    if "cogging_amplitude" in d:
        ckw["amplitude"] = _number(d, "cogging_amplitude", where)
    if "cogging_poles" in d:
        p = d["cogging_poles"]
        if isinstance(p, bool) or not isinstance(p, int):
            raise ValueError(f"{where}.cogging_poles must be an integer")
        ckw["poles"] = p
    if "cogging_coefficients" in d:
        c = d["cogging_coefficients"]
        if not isinstance(c, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in c):
            raise ValueError(f"{where}.cogging_coefficients must be an array of numbers")
        ckw["coefficients"] = tuple(float(x) for x in c)
    try:
        friction = FrictionParams(**fkw) if d.get("friction", False) else None
        cogging = CoggingParams(**ckw) if d.get("cogging", False) else None
    except ValueError as e:
        raise ValueError(f"{where}: {e}") from e
    return Disturbances(friction=friction, cogging=cogging)


STEPPING_KEYS = ("dt", "tol", "order")  # the [simulation] keys that choose the stepping


def stepping_from_options(options, where: str = "simulation") -> Stepping:
    """The stepping that the keys ``tol``, ``dt``, ``order`` of ``[simulation]`` give (any subset).

    ``tol = 0`` means fixed steps of ``dt``: ``stepping.Fixed(dt, order)``; otherwise
    ``stepping.Adaptive(tol, max_dt=dt, order)``; missing keys take the defaults.
    A ValueError names an unknown key or a bad value as ``where.key``.
    """
    options = {} if options is None else dict(options)
    unknown = sorted(set(options) - set(STEPPING_KEYS))
    if unknown:
        raise ValueError(f"unknown key {where}.{unknown[0]} (stepping keys: {', '.join(STEPPING_KEYS)})")
    for key, positive in (("tol", False), ("dt", True)):
        if options.get(key) is not None:
            check_real(where, key, options[key], positive=positive)
    tol, dt, order = (options.get(k) for k in ("tol", "dt", "order"))
    if dt is not None and dt < MIN_STEP:
        raise ValueError(f"{where}.dt = {dt:g} s is below the smallest step the integrator takes, {MIN_STEP:g} s")
    if order is not None and (isinstance(order, bool) or not isinstance(order, int) or order not in ORDERS):
        raise ValueError(f"{where}.order must be 1, 2 or 3, got {order!r}")
    dt = DEFAULT_DT if dt is None else dt
    if tol == 0:
        return Fixed(dt) if order is None else Fixed(dt, order)
    return Adaptive(DEFAULT_TOL if tol is None else tol, dt, order)


CONTROL_KEYS = frozenset({"kp", "kd", "feedforward", "theta_ref"})  # [control] of a scenario
FEEDFORWARDS = ("none", "rigid")


def control_from_dict(c: Any, n_motors: int, *, allowed: frozenset[str] = CONTROL_KEYS, where: str = "control") -> dict:
    """A [control] table -> ``feedforward`` ("none" | "rigid"), PD gains ``kp``, ``kd`` (lists of N)
    and ``theta_ref`` (N fixed motor angles, rad, the PD holds instead of following a path).

    A gain given as one number applies to every motor; gains are N m/rad and N m s/rad
    (``allowed`` may name further gains, e.g. the paper pipeline's ``kd_pd``).
    """
    from flexarm_pin.control.controllers import check_gains

    _check_keys(c, set(allowed), where)
    out: dict[str, Any] = {}
    if "theta_ref" in allowed and "theta_ref" in c:
        ref = c["theta_ref"]
        if isinstance(ref, (int, float)) and not isinstance(ref, bool):
            ref = [ref] * n_motors
        try:
            theta = np.asarray(ref, dtype=float)
        except (TypeError, ValueError) as e:
            raise ValueError(f"{where}.theta_ref must be numbers (rad), got {ref!r}") from e
        if theta.shape != (n_motors,) or not np.all(np.isfinite(theta)):
            raise ValueError(f"{where}.theta_ref must hold {n_motors} finite angles (rad, one per motor), got {ref!r}")
        if "kp" not in c:
            raise ValueError(f"{where}.theta_ref needs {where}.kp and {where}.kd (the PD that holds it)")
        out["theta_ref"] = theta.tolist()
    for name in sorted(set(allowed) - {"feedforward", "theta_ref"}):
        if name in c:
            g = c[name]
            if isinstance(g, (int, float)) and not isinstance(g, bool):
                g = [g] * n_motors
            out[name] = check_gains(f"{where}.{name}", g, n_motors).tolist()
    if "feedforward" in allowed:
        out["feedforward"] = c.get("feedforward", "none")
        if out["feedforward"] not in FEEDFORWARDS:
            raise ValueError(f"{where}.feedforward must be one of {FEEDFORWARDS}, got {out['feedforward']!r}")
        if ("kp" in out) != ("kd" in out):
            raise ValueError(f"{where}.kp and {where}.kd go together")
    return out


SIMULATION_KEYS = {k: f"simulation.{k}" for k in ("duration", "output_dt", "dt", "tol")}  # names in messages


@dataclass(frozen=True)
class SimulationSettings:
    """The ``[simulation]`` table; a ValueError names a bad key, or both keys that do not fit together
    (``stepping.check_times``), as ``simulation.key``."""

    duration: float = 1.5  # s
    output_dt: float = 1e-3  # s
    dt: float | None = None  # s, largest (or, with tol = 0, fixed) step; None: the integrator's default
    tol: float | None = None  # m, local tip error tolerance; 0: fixed steps; None: the integrator's default
    order: int | None = None  # BDF order 1-3; None: the integrator's default
    save: str = "all"  # what the run file keeps: "all", "ends" or "signals" (results.RunResult.save)

    def __post_init__(self) -> None:
        where = "simulation"
        for name in ("duration", "output_dt"):
            check_real(where, name, getattr(self, name), positive=True)
        if self.dt is not None:
            check_real(where, "dt", self.dt, positive=True)
        if self.tol is not None:
            check_real(where, "tol", self.tol, positive=False)
        order = self.order
        if order is not None and (isinstance(order, bool) or not isinstance(order, int) or order not in ORDERS):
            raise ValueError(f"{where}.order must be 1, 2 or 3, got {self.order!r}")
        from flexarm_pin.simulation.results import (
            SAVE_MODES,  # the run file's owner; pinocchio, which a scenario's run imports anyway
        )

        if self.save not in SAVE_MODES:
            raise ValueError(f"{where}.save must be one of {', '.join(repr(m) for m in SAVE_MODES)}, got {self.save!r}")
        stepping = self.stepping
        check_times(self.duration, self.output_dt, stepping, keys=SIMULATION_KEYS, output_at_least_dt=True)

    @property
    def stepping(self) -> Stepping:
        """The stepping of ``integrate.simulate`` these settings choose (``stepping_from_options``)."""
        options = {k: getattr(self, k) for k in STEPPING_KEYS if getattr(self, k) is not None}
        return stepping_from_options(options)


@dataclass(frozen=True)
class TrajectorySettings:
    """Desired tip path of a scenario (eqs. 20-22); a ValueError names a bad field as ``trajectory.name``."""

    kind: str  # "linear" | "parabolic"
    t_f: float | None = None  # s; None: the paper's
    extension: float = 0.5  # s
    elbow: int = 1  # +1 or -1 (trajectories.TipPath)

    def __post_init__(self) -> None:
        where = "trajectory"
        if self.kind not in KINDS:
            raise ValueError(f"{where}.kind must be 'linear' or 'parabolic', got {self.kind!r}")
        if self.t_f is not None:
            check_real(where, "t_f", self.t_f, positive=True)
        check_real(where, "extension", self.extension, positive=False)
        if isinstance(self.elbow, bool) or not isinstance(self.elbow, int) or self.elbow not in (1, -1):
            raise ValueError(f"{where}.elbow must be 1 or -1, got {self.elbow!r}")


ArmSource = ArmParams | UrdfText  # a scenario's arm: parameters, or a URDF (model.ArmModel.from_source)


@dataclass(frozen=True)
class InitialSettings:
    """The ``[initial]`` table: motor angles and rates at t = 0, or the static equilibrium."""

    theta: tuple[float, ...] | None = None  # rad, motor angles (relative, eq. 1); None: zeros
    rates: tuple[float, ...] | None = None  # rad/s, motor rates, each link turning rigidly; None: at rest
    equilibrium: bool = False  # start at the static equilibrium (gravity, initial torques, prescribed angles)


def _numbers(table: dict, key: str, where: str) -> tuple[float, ...]:
    x = table[key]
    if not isinstance(x, list) or not x or any(isinstance(a, bool) or not isinstance(a, (int, float)) for a in x):
        raise ValueError(f"{where}.{key} must be a non-empty array of numbers, got {x!r}")
    if not all(math.isfinite(a) for a in x):
        raise ValueError(f"{where}.{key} must be finite, got {x!r}")
    return tuple(float(a) for a in x)


def initial_from_dict(d: dict, where: str = "initial") -> InitialSettings:
    _check_keys(d, {"theta", "rates", "equilibrium"}, where)
    if "equilibrium" in d and not isinstance(d["equilibrium"], bool):
        raise ValueError(f"{where}.equilibrium must be true or false")
    return InitialSettings(
        theta=_numbers(d, "theta", where) if "theta" in d else None,
        rates=_numbers(d, "rates", where) if "rates" in d else None,
        equilibrium=d.get("equilibrium", False),
    )


@dataclass(frozen=True)
class Scenario:
    """A scenario file, resolved: arm (parameters or URDF text), settings, input, disturbances."""

    arm: ArmSource
    simulation: SimulationSettings = field(default_factory=SimulationSettings)
    torque_table: Path | None = None
    disturbances: Disturbances = field(default_factory=Disturbances)
    trajectory: TrajectorySettings | None = None
    extra: dict = field(default_factory=dict)  # further sections, validated by their owners
    control: dict = field(default_factory=dict)  # the [control] table as written (control_from_dict resolves it)
    after_end: str | None = None  # [input] after_end: "zero" | "hold"; None: a table ending before the run is an error
    motor_angles: Path | None = None  # CSV t,theta_<i>,...: motors driven along prescribed angles
    initial: InitialSettings = field(default_factory=InitialSettings)
    arm_note: str | None = None  # ArmFile.note of the arm file that arm = "..." names


SCENARIO_SECTIONS = {"arm", "simulation", "input", "disturbances", "trajectory", "control", "initial"}
INPUT_KEYS = {"torque_table", "motor_angles", "after_end"}
AFTER_END = ("hold", "zero")  # what a table gives after its last time (control.TorqueTable, run_inputs)


def _scenario_arm_file(path: Path) -> ArmFile:
    """``read_arm_file`` of the file a scenario's ``arm = "..."`` names; its errors start ``arm:``."""
    try:
        return read_arm_file(path)
    except ValueError as e:
        raise ValueError(f"arm: {e}") from e


def with_arm_file(d: dict, base: Path) -> dict:
    """A scenario dict whose top-level ``arm = "arm.toml"`` (relative to ``base``) is replaced by the arm
    file's tables, as if pasted under ``[arm]``: what a study merges over and varies. The file is checked
    as ``scenario_from_dict`` checks it; a dict without that key is returned as it is."""
    if not isinstance(d.get("arm"), str):
        return d
    path = base / d["arm"]
    _scenario_arm_file(path)
    return {**d, "arm": read_toml(path)}


def scenario_from_dict(d: dict, base: Path, *, extra_sections: frozenset[str] = frozenset()) -> Scenario:
    _check_keys(d, SCENARIO_SECTIONS | set(extra_sections), "scenario")
    arm_d = d.get("arm", {})
    arm: ArmSource
    arm_note = None
    if isinstance(arm_d, str):  # arm = "arm.toml": an arm file, read as flexarm modes and generate read it
        arm_file = _scenario_arm_file(base / arm_d)
        arm, arm_note = arm_file.arm, arm_file.note()
    elif not isinstance(arm_d, dict):
        raise ValueError(f"arm must be an arm file name (a string) or a table, got {arm_d!r}")
    elif "urdf" in arm_d:
        _check_keys(arm_d, {"urdf"}, "arm")
        upath = base / str(arm_d["urdf"])
        try:
            arm = UrdfText(upath.read_text(), upath)
        except OSError as e:
            raise ValueError(f"arm.urdf: cannot read {upath}: {e.strerror}") from e
        except ValueError as e:
            raise ValueError(f"arm.urdf: {upath} is empty") from e
    else:
        arm = arm_from_dict(arm_d, "arm")
    sim_d = _check_keys(d.get("simulation", {}), {f.name for f in fields(SimulationSettings)}, "simulation")
    sim_kw: dict[str, Any] = {k: _number(sim_d, k, "simulation") for k in sim_d if k not in ("order", "save")}
    for key in ("order", "save"):
        if key in sim_d:
            sim_kw[key] = sim_d[key]
    sim = SimulationSettings(**sim_kw)
    inp = _check_keys(d.get("input", {}), INPUT_KEYS, "input")
    for key in ("torque_table", "motor_angles"):
        if key in inp and not isinstance(inp[key], str):
            raise ValueError(f"input.{key} must be a file name (a string)")
    table = base / inp["torque_table"] if "torque_table" in inp else None
    angles = base / inp["motor_angles"] if "motor_angles" in inp else None
    after_end = inp.get("after_end")
    if after_end is not None and after_end not in AFTER_END:
        raise ValueError(f"input.after_end must be one of {', '.join(repr(a) for a in AFTER_END)}, got {after_end!r}")
    dist = disturbances_from_dict(d.get("disturbances", {}))
    traj = None
    if "trajectory" in d:
        t = _check_keys(d["trajectory"], {"kind", "t_f", "extension", "elbow"}, "trajectory")
        traj = TrajectorySettings(
            kind=t.get("kind", ""),
            t_f=_number(t, "t_f", "trajectory") if "t_f" in t else None,
            extension=_number(t, "extension", "trajectory") if "extension" in t else 0.5,
            elbow=t.get("elbow", 1),
        )
    extra = {k: d[k] for k in extra_sections if k in d}
    control = d.get("control", {})
    if not isinstance(control, dict):
        raise ValueError("control must be a table")
    initial = initial_from_dict(d.get("initial", {}))
    return Scenario(
        arm, sim, table, dist, traj, extra, control, after_end, motor_angles=angles, initial=initial, arm_note=arm_note
    )


ARM_FILE_LINE = re.compile(r"""\s*arm\s*=\s*["']""")  # a top-level arm = "arm.toml"
TABLE_HEADER = re.compile(r"\s*\[")


def _arm_file_beside_table(text: str) -> bool:
    """Whether TOML that does not parse gives both a top-level ``arm = "..."`` and an ``[arm]`` table (or
    ``arm.`` keys): TOML itself calls that a value overwritten, without naming either."""
    lines = text.splitlines(keepends=True)
    top = next((i for i, line in enumerate(lines) if TABLE_HEADER.match(line)), len(lines))
    for i in range(top):
        if ARM_FILE_LINE.match(lines[i]):
            try:
                rest = tomllib.loads("".join(lines[:i] + lines[i + 1 :]))
            except tomllib.TOMLDecodeError:
                return False
            return isinstance(rest.get("arm"), dict)
    return False


def read_scenario(path: str | Path) -> dict:
    """``read_toml`` of a scenario, whose one error TOML cannot name is an arm file beside an ``[arm]`` table."""
    path = Path(path)
    try:
        return read_toml(path)
    except ValueError as e:
        try:
            both = _arm_file_beside_table(path.read_text())
        except (OSError, UnicodeDecodeError):
            both = False
        if both:
            raise ValueError(f'{path}: give the arm as arm = "FILE" (an arm file) or as an [arm] table, not both') from e
        raise


def load_scenario(path: str | Path, *, extra_sections: frozenset[str] = frozenset()) -> Scenario:
    path = Path(path)
    return scenario_from_dict(read_scenario(path), path.parent, extra_sections=extra_sections)
