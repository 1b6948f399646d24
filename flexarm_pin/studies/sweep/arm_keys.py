"""The arm keys a study varies: checked against the base arm, and set in a point's scenario.

    arm.links.X, arm.links[i].X                 a link's key (every link, or link i, 1-based)
    arm.links[i].end_body.mass / .inertia       the body bolted to link i's end (the base gives it)
    arm.links[i].end_body.offset[j]             its offset, j = 1 (along) or 2 (across)
    arm.payload.mass / .inertia / .offset[j]    the payload
    arm.gravity[j]                              a component of the base arm's gravity (m/s^2)
    arm.sensors.<name>.X                        a key of the base arm's instrument <name>
    arm.urdf                                    a URDF file instead of parameters

``parts`` are ``study.parse_key``'s (name, index) pairs after ``arm``.
"""

from __future__ import annotations

from typing import Any

from flexarm_pin.config.files import LINK_KEYS, PAYLOAD_KEYS
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.instruments import KEYS as SENSOR_KEYS
from flexarm_pin.model.params import ArmParams

PAIRS = ("offset", "gravity")  # (along, across) or (g_x, g_y): varied one item at a time
BODY_KEYS = ("mass", "inertia", "offset")  # of an end_body
FORM = (
    "arm keys are arm.links.<key>, arm.links[i].<key>, arm.links[i].end_body.<key>, arm.payload.<key>, "
    "arm.gravity[j], arm.sensors.<name>.<key> or arm.urdf"
)


def check_arm_key(where: str, parts: list[tuple[str, int | None]], run: str, arm: dict) -> None:
    """A ValueError naming ``where`` unless ``parts`` address a value of the base ``arm`` (a dict) that can vary."""
    name, i = parts[0]
    if name == "urdf" and len(parts) == 1 and i is None:
        if run == "paper":
            raise ConfigError(f"{where}: run = 'paper' needs arm parameters, not a URDF")
        return
    if "urdf" in arm:
        raise ConfigError(f"{where}: the base arm is a URDF; only arm.urdf can vary")
    if name == "links" and len(parts) >= 2:
        _check_link_key(where, parts, arm)
    elif name == "payload" and i is None and len(parts) == 2:
        _check_leaf(where, parts[1], PAYLOAD_KEYS, "payload")
    elif name == "gravity" and len(parts) == 1:
        if "gravity" not in arm:
            raise ConfigError(f"{where}: the base arm gives no gravity to vary (set arm.gravity = [g_x, g_y] in the base)")
        _check_leaf(where, parts[0], {"gravity"}, "arm")
    elif name == "sensors" and i is None and len(parts) == 3 and parts[1][1] is None:
        _check_sensor_key(where, parts[1][0], parts[2], arm)
    else:
        raise ConfigError(f"{where}: {FORM}")


def _check_link_key(where: str, parts: list[tuple[str, int | None]], arm: dict) -> None:
    i = parts[0][1]
    leaf, j = parts[1]
    links = arm.get("links", [{} for _ in ArmParams().links])
    if i is not None and not 1 <= i <= len(links):
        raise ConfigError(f"{where}: the base arm has links [1] to [{len(links)}]")
    if leaf == "end_body" and j is None and len(parts) == 3:
        chosen = links if i is None else [links[i - 1]]
        if not all(isinstance(link.get("end_body"), dict) for link in chosen):
            raise ConfigError(f"{where}: the base arm's link has no end_body to vary (give it, with its mass and inertia)")
        _check_leaf(where, parts[2], set(BODY_KEYS), "end_body")
        return
    if len(parts) != 2 or j is not None or leaf not in LINK_KEYS or leaf == "end_body":
        allowed = ", ".join([*sorted(LINK_KEYS - {"end_body"}), "end_body.mass", "end_body.inertia", "end_body.offset[j]"])
        raise ConfigError(f"{where}: unknown link key {leaf!r} (allowed: {allowed})")


def _check_sensor_key(where: str, sensor: str, part: tuple[str, int | None], arm: dict) -> None:
    sensors = arm.get("sensors", {})
    table = sensors.get(sensor) if isinstance(sensors, dict) else None
    if not isinstance(table, dict) or table.get("kind") not in SENSOR_KEYS:
        known = ", ".join(sorted(sensors)) if isinstance(sensors, dict) and sensors else "none"
        raise ConfigError(f"{where}: the base arm has no instrument {sensor!r} (instruments: {known})")
    key, j = part
    allowed = SENSOR_KEYS[table["kind"]] - {"kind"}
    if key == "axes":
        raise ConfigError(f"{where}: not supported in studies (an accelerometer's axes are a list of names)")
    if key not in allowed or j is not None:
        raise ConfigError(f"{where}: unknown key {key!r} of a {table['kind']} (allowed: {', '.join(sorted(allowed - {'axes'}))})")


def _check_leaf(where: str, part: tuple[str, int | None], allowed: set[str], owner: str) -> None:
    key, j = part
    if key not in allowed:
        raise ConfigError(f"{where}: unknown {owner} key {key!r} (allowed: {', '.join(sorted(allowed))})")
    if key in PAIRS and (j is None or not 1 <= j <= 2):
        raise ConfigError(f"{where}: {key} is a pair; vary one item, {key}[1] or {key}[2]")
    if key not in PAIRS and j is not None:
        raise ConfigError(f"{where}: {owner}.{key} is not a list")


def set_arm_value(d: dict, parts: list[tuple[str, int | None]], value: Any) -> None:
    """Set a checked arm key in the scenario dict ``d`` (in place): every link's for ``arm.links.X``."""
    name, i = parts[0]
    if name == "urdf":
        d["arm"] = {"urdf": value}
        return
    arm = d.setdefault("arm", {})
    if name == "links":
        links = arm.setdefault("links", [{} for _ in ArmParams().links])
        for link in links if i is None else [links[i - 1]]:
            _set(link, parts[1:], value)
    else:
        _set(arm, parts, value)


def _set(table: dict, parts: list[tuple[str, int | None]], value: Any) -> None:
    for key, _ in parts[:-1]:
        table = table.setdefault(key, {})
    key, j = parts[-1]
    if j is None:
        table[key] = value
    else:  # a pair: an offset defaults to (0, 0); gravity is in the base (check_arm_key)
        items = list(table.get(key, [0.0, 0.0]))
        items[j - 1] = value
        table[key] = items
