"""TOML arm files (docs/formats.md, Arm description) -> ``ArmParams``, and back.

Strict: an unknown key, a wrong type or an invalid value is a ``ValueError``
whose message names it.  ``config.files`` gives these names as well.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

from flexarm_pin.core.checks import check_keys, read_number, read_pair
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.instruments import check_instruments, instrument_to_table, instruments_from_dict
from flexarm_pin.model.params import ArmParams, EndBodyParams, LinkParams, PayloadParams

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
    "drive_stiffness",
    "drive_damping",
}


DRIVE_KEYS = ("drive_stiffness", "drive_damping")  # a compliant drive (absent: the rigid drive)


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
        raise ConfigError(f"file not found: {path}") from e
    except tomllib.TOMLDecodeError as e:
        raise ConfigError(f"malformed TOML in {path}: {e}") from e
    except OSError as e:
        raise ConfigError(f"cannot read {path}: {e.strerror}") from e


def end_body_from_table(table: Any, where: str) -> EndBodyParams:
    """A link's ``end_body = {mass, inertia, offset}`` -> EndBodyParams; mass and inertia required."""
    check_keys(table, END_BODY_KEYS, where)
    for key in END_BODY_REQUIRED:
        if key not in table:
            raise ConfigError(f"{where}.{key} is missing (an end body gives its mass and inertia)")
    kw: dict[str, Any] = {key: read_number(table, key, where) for key in END_BODY_REQUIRED}
    if "offset" in table:
        kw["offset"] = read_pair(table, "offset", where)
    try:
        return EndBodyParams(**kw)
    except ValueError as e:
        raise ConfigError(str(e).replace("end_body.", f"{where}.", 1)) from e


def link_from_table(table: dict, where: str) -> LinkParams:
    """One ``[[links]]`` table -> LinkParams (paper defaults for missing keys)."""
    check_keys(table, LINK_KEYS, where)
    kw: dict[str, Any] = {}
    if "rigid" in table:
        if not isinstance(table["rigid"], bool):
            raise ConfigError(f"{where}.rigid must be true or false")
        kw["rigid"] = table["rigid"]
        if kw["rigid"]:
            given = [k for k in RIGID_EXCLUDED if k in table]
            if given:
                raise ConfigError(f"{where}.{given[0]} does not apply to a rigid link (rigid = true)")
    for key in ("length", "mass", "EI", "damping", "hub_mass", "hub_inertia", "width", "thickness", *DRIVE_KEYS):
        if key in table:
            kw[key] = read_number(table, key, where)
    if "segments" in table:
        n = table["segments"]
        if isinstance(n, bool) or not isinstance(n, int):
            raise ConfigError(f"{where}.segments must be an integer, got {n!r}")
        kw["segments"] = n
    if "discretization" in table:
        if not isinstance(table["discretization"], str):
            raise ConfigError(f"{where}.discretization must be a string")
        kw["discretization"] = table["discretization"]
    if "end_body" in table:
        kw["end_body"] = end_body_from_table(table["end_body"], f"{where}.end_body")
    material = {"youngs_modulus", "second_moment"} & table.keys()
    if material:
        if "EI" in table:
            raise ConfigError(f"{where}: give EI or youngs_modulus and second_moment, not both")
        if material != {"youngs_modulus", "second_moment"}:
            raise ConfigError(f"{where}: youngs_modulus and second_moment go together")
        kw["EI"] = read_number(table, "youngs_modulus", where) * read_number(table, "second_moment", where)
    damping_given = [k for k in DAMPING_KEYS if k in table]
    if len(damping_given) > 1:
        raise ConfigError(f"{where}: give {damping_given[0]} or {damping_given[1]}, not both")
    if "damping_ratio" in table:
        kw["damping_ratio"] = read_number(table, "damping_ratio", where)
    viscous = None  # C_v J_l, Pa s m^4, of material damping
    if "viscous_modulus" in table:
        if "second_moment" not in table:
            raise ConfigError(f"{where}.viscous_modulus needs second_moment")
        viscous = read_number(table, "viscous_modulus", where) * read_number(table, "second_moment", where)
    try:
        link = LinkParams(**kw)
        # material damping C_v (Pa s): c = C_v J_l / eta (paper, after eq. 10), eta the link's own rod length
        return link if viscous is None else replace(link, damping=viscous / link.rod_length)
    except ValueError as e:
        raise ConfigError(str(e).replace("link.", f"{where}.", 1)) from e


SENSOR_MODEL_KIND = "sensor_model"  # a [sensors.<signal>] table of an identified arm: what a rig logs of a model signal


def instrument_tables(sensors: Any) -> Any:
    """An arm file's ``[sensors]`` without its sensor models (``kind = "sensor_model"``, read by identify and predict)."""
    if not isinstance(sensors, dict):
        return sensors  # instruments_from_dict names the problem
    return {k: t for k, t in sensors.items() if not (isinstance(t, dict) and t.get("kind") == SENSOR_MODEL_KIND)}


def arm_from_dict(d: dict, where: str = "arm") -> ArmParams:
    """An arm-file dict (``links``, ``payload``, ``gravity``, ``sensors``) -> ArmParams; empty means the paper's arm."""
    check_keys(d, set(ARM_KEYS), where)
    links = d.get("links")
    if links is None:
        link_params = ArmParams().links
    else:
        if not isinstance(links, list) or not links:
            raise ConfigError(f"{where}.links must be a non-empty array of tables ([[links]])")
        link_params = tuple(link_from_table(t, f"{where}.links[{i}]") for i, t in enumerate(links, start=1))
    payload = PayloadParams()
    if "payload" in d:
        p = check_keys(d["payload"], PAYLOAD_KEYS, f"{where}.payload")
        try:
            kw: dict[str, Any] = {k: read_number(p, k, f"{where}.payload") for k in p if k != "offset"}
            if "offset" in p:
                kw["offset"] = read_pair(p, "offset", f"{where}.payload")
            payload = PayloadParams(**kw)
        except ValueError as e:
            raise ConfigError(str(e).replace("payload.", f"{where}.payload.", 1)) from e
    gravity = read_pair(d, "gravity", where) if "gravity" in d else None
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
        if not link.compliant_drive:
            for key in DRIVE_KEYS:
                d.pop(key)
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
            raise ConfigError(f"links must be an integer of at least 1, got {links!r}")
        ls = (ls + [ls[-1]] * links)[:links]
    if segments is not None:
        if len(segments) == 1:
            segments = segments * len(ls)
        if len(segments) != len(ls):
            raise ConfigError(f"segments gives {len(segments)} values for {len(ls)} links")
        ls = [replace(link, segments=n) for link, n in zip(ls, segments, strict=True)]
    return replace(arm, links=tuple(ls))  # the payload, gravity and instruments kept
