"""TOML input: arm files and scenarios (docs/formats.md) -> parameter objects.

Strict: an unknown key, a wrong type or an invalid value is a ``ValueError``
whose message names it.  Paths inside a scenario are relative to its file.

The scenario's reader is here; the arm file's is ``config.arm_file``, whose names this module
gives as well (``__all__``).
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import numpy as np

from flexarm_pin.config.arm_file import (
    ARM_KEYS,
    DAMPING_KEYS,
    DRIVE_KEYS,
    END_BODY_KEYS,
    END_BODY_REQUIRED,
    GIVEN_AS,
    LINK_KEYS,
    PAYLOAD_KEYS,
    RIG_LINK_KEYS,
    RIG_PAYLOAD_KEYS,
    RIGID_EXCLUDED,
    ArmFile,
    arm_from_dict,
    arm_to_dict,
    arm_to_toml,
    defaulted_keys,
    end_body_from_table,
    is_arm_file,
    link_from_table,
    load_arm,
    read_arm_file,
    read_toml,
    with_segments,
)
from flexarm_pin.control.trajectories import KINDS
from flexarm_pin.core.checks import check_keys, read_number
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams, check_real
from flexarm_pin.model.torques import CoggingParams, Disturbances, FrictionParams
from flexarm_pin.model.urdf import UrdfText
from flexarm_pin.simulation.stepping import (
    DEFAULT_DT,
    DEFAULT_TOL,
    Adaptive,
    Fixed,
    Stepping,
    check_order,
    check_step,
    check_times,
)

__all__ = [  # the arm file's names too, where they have always been imported from
    "ARM_FILE_LINE",
    "ARM_KEYS",
    "COGGING_KEYS",
    "CONTROL_KEYS",
    "DAMPING_KEYS",
    "DRIVE_KEYS",
    "END_BODY_KEYS",
    "END_BODY_REQUIRED",
    "FEEDFORWARDS",
    "FRICTION_KEYS",
    "GIVEN_AS",
    "INPUT_KEYS",
    "LINK_KEYS",
    "PAYLOAD_KEYS",
    "RIGID_EXCLUDED",
    "RIG_LINK_KEYS",
    "RIG_PAYLOAD_KEYS",
    "SCENARIO_SECTIONS",
    "SIMULATION_KEYS",
    "STEPPING_KEYS",
    "TABLE_HEADER",
    "ArmFile",
    "ArmSource",
    "InitialSettings",
    "Scenario",
    "SimulationSettings",
    "TrajectorySettings",
    "arm_from_dict",
    "arm_to_dict",
    "arm_to_toml",
    "control_from_dict",
    "defaulted_keys",
    "disturbances_from_dict",
    "end_body_from_table",
    "initial_from_dict",
    "is_arm_file",
    "link_from_table",
    "load_arm",
    "load_scenario",
    "read_arm_file",
    "read_scenario",
    "read_toml",
    "scenario_from_dict",
    "stepping_from_options",
    "with_arm_file",
    "with_segments",
]


FRICTION_KEYS = {
    "friction_stiffness": "stiffness",
    "static_torque": "static_torque",
    "coulomb_torque": "coulomb_torque",
    "stribeck_velocity": "stribeck_velocity",
}
COGGING_KEYS = {"cogging_amplitude": "amplitude", "cogging_poles": "poles", "cogging_coefficients": "coefficients"}


def disturbances_from_dict(d: dict, where: str = "disturbances") -> Disturbances:
    check_keys(d, {"friction", "cogging"} | set(FRICTION_KEYS) | set(COGGING_KEYS), where)
    for flag in ("friction", "cogging"):
        if flag in d and not isinstance(d[flag], bool):
            raise ConfigError(f"{where}.{flag} must be true or false")
    fkw = {}
    for key, name in FRICTION_KEYS.items():
        if key in d:
            fkw[name] = read_number(d, key, where)
    ckw: dict[str, Any] = {}
    if "cogging_amplitude" in d:
        ckw["amplitude"] = read_number(d, "cogging_amplitude", where)
    if "cogging_poles" in d:
        p = d["cogging_poles"]
        if isinstance(p, bool) or not isinstance(p, int):
            raise ConfigError(f"{where}.cogging_poles must be an integer")
        ckw["poles"] = p
    if "cogging_coefficients" in d:
        c = d["cogging_coefficients"]
        if not isinstance(c, list) or not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in c):
            raise ConfigError(f"{where}.cogging_coefficients must be an array of numbers")
        ckw["coefficients"] = tuple(float(x) for x in c)
    try:
        friction = FrictionParams(**fkw) if d.get("friction", False) else None
        cogging = CoggingParams(**ckw) if d.get("cogging", False) else None
    except ValueError as e:
        raise ConfigError(f"{where}: {e}") from e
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
        raise ConfigError(f"unknown key {where}.{unknown[0]} (stepping keys: {', '.join(STEPPING_KEYS)})")
    for key, positive in (("tol", False), ("dt", True)):
        if options.get(key) is not None:
            check_real(where, key, options[key], positive=positive)
    tol, dt, order = (options.get(k) for k in ("tol", "dt", "order"))
    if dt is not None:
        check_step(f"{where}.dt", dt)
    check_order(where, order, optional=True)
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

    check_keys(c, set(allowed), where)
    out: dict[str, Any] = {}
    if "theta_ref" in allowed and "theta_ref" in c:
        ref = c["theta_ref"]
        if isinstance(ref, (int, float)) and not isinstance(ref, bool):
            ref = [ref] * n_motors
        try:
            theta = np.asarray(ref, dtype=float)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"{where}.theta_ref must be numbers (rad), got {ref!r}") from e
        if theta.shape != (n_motors,) or not np.all(np.isfinite(theta)):
            raise ConfigError(f"{where}.theta_ref must hold {n_motors} finite angles (rad, one per motor), got {ref!r}")
        if "kp" not in c:
            raise ConfigError(f"{where}.theta_ref needs {where}.kp and {where}.kd (the PD that holds it)")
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
            raise ConfigError(f"{where}.feedforward must be one of {FEEDFORWARDS}, got {out['feedforward']!r}")
        if ("kp" in out) != ("kd" in out):
            raise ConfigError(f"{where}.kp and {where}.kd go together")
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
        check_order(where, self.order, optional=True)
        from flexarm_pin.simulation.results import (
            SAVE_MODES,  # the run file's owner; pinocchio, which a scenario's run imports anyway
        )

        if self.save not in SAVE_MODES:
            raise ConfigError(f"{where}.save must be one of {', '.join(repr(m) for m in SAVE_MODES)}, got {self.save!r}")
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
            raise ConfigError(f"{where}.kind must be 'linear' or 'parabolic', got {self.kind!r}")
        if self.t_f is not None:
            check_real(where, "t_f", self.t_f, positive=True)
        check_real(where, "extension", self.extension, positive=False)
        if isinstance(self.elbow, bool) or not isinstance(self.elbow, int) or self.elbow not in (1, -1):
            raise ConfigError(f"{where}.elbow must be 1 or -1, got {self.elbow!r}")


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
        raise ConfigError(f"{where}.{key} must be a non-empty array of numbers, got {x!r}")
    if not all(math.isfinite(a) for a in x):
        raise ConfigError(f"{where}.{key} must be finite, got {x!r}")
    return tuple(float(a) for a in x)


def initial_from_dict(d: dict, where: str = "initial") -> InitialSettings:
    check_keys(d, {"theta", "rates", "equilibrium"}, where)
    if "equilibrium" in d and not isinstance(d["equilibrium"], bool):
        raise ConfigError(f"{where}.equilibrium must be true or false")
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


def _scenario_arm_file(path: Path) -> ArmFile:
    """``read_arm_file`` of the file a scenario's ``arm = "..."`` names; its errors start ``arm:``."""
    try:
        return read_arm_file(path)
    except ValueError as e:
        raise ConfigError(f"arm: {e}") from e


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
    check_keys(d, SCENARIO_SECTIONS | set(extra_sections), "scenario")
    arm_d = d.get("arm", {})
    arm: ArmSource
    arm_note = None
    if isinstance(arm_d, str):  # arm = "arm.toml": an arm file, read as flexarm modes and generate read it
        arm_file = _scenario_arm_file(base / arm_d)
        arm, arm_note = arm_file.arm, arm_file.note()
    elif not isinstance(arm_d, dict):
        raise ConfigError(f"arm must be an arm file name (a string) or a table, got {arm_d!r}")
    elif "urdf" in arm_d:
        if "sensors" in arm_d:  # mounted on the bodies of arm parameters (model.instruments): a URDF has none
            raise ConfigError(
                'arm.sensors: instruments need the arm\'s parameters ([arm] tables or arm = "ARM.toml"), not a URDF'
            )
        check_keys(arm_d, {"urdf"}, "arm")
        upath = base / str(arm_d["urdf"])
        try:
            arm = UrdfText(upath.read_text(), upath)
        except OSError as e:
            raise ConfigError(f"arm.urdf: cannot read {upath}: {e.strerror}") from e
        except ValueError as e:
            raise ConfigError(f"arm.urdf: {upath} is empty") from e
    else:
        arm = arm_from_dict(arm_d, "arm")
    sim_d = check_keys(d.get("simulation", {}), {f.name for f in fields(SimulationSettings)}, "simulation")
    sim_kw: dict[str, Any] = {k: read_number(sim_d, k, "simulation") for k in sim_d if k not in ("order", "save")}
    for key in ("order", "save"):
        if key in sim_d:
            sim_kw[key] = sim_d[key]
    sim = SimulationSettings(**sim_kw)
    inp = check_keys(d.get("input", {}), INPUT_KEYS, "input")
    for key in ("torque_table", "motor_angles"):
        if key in inp and not isinstance(inp[key], str):
            raise ConfigError(f"input.{key} must be a file name (a string)")
    table = base / inp["torque_table"] if "torque_table" in inp else None
    angles = base / inp["motor_angles"] if "motor_angles" in inp else None
    after_end = inp.get("after_end")
    if after_end is not None:
        from flexarm_pin.control.controllers import AFTER_END  # the tables' own words, read only when given

        if after_end not in AFTER_END:
            raise ConfigError(f"input.after_end must be one of {', '.join(repr(a) for a in AFTER_END)}, got {after_end!r}")
    dist = disturbances_from_dict(d.get("disturbances", {}))
    traj = None
    if "trajectory" in d:
        t = check_keys(d["trajectory"], {"kind", "t_f", "extension", "elbow"}, "trajectory")
        traj = TrajectorySettings(
            kind=t.get("kind", ""),
            t_f=read_number(t, "t_f", "trajectory") if "t_f" in t else None,
            extension=read_number(t, "extension", "trajectory") if "extension" in t else 0.5,
            elbow=t.get("elbow", 1),
        )
    extra = {k: d[k] for k in extra_sections if k in d}
    control = d.get("control", {})
    if not isinstance(control, dict):
        raise ConfigError("control must be a table")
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
            raise ConfigError(f'{path}: give the arm as arm = "FILE" (an arm file) or as an [arm] table, not both') from e
        raise


def load_scenario(path: str | Path, *, extra_sections: frozenset[str] = frozenset()) -> Scenario:
    path = Path(path)
    return scenario_from_dict(read_scenario(path), path.parent, extra_sections=extra_sections)
