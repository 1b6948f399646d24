"""The fitted arm keys that ArmParams does not hold as such: a tilted base's gravity, the material damping.

identify config (``identify.config``) -> ``identify.parameters`` -> (this module) start values, checks, and the
arm they give -> ``parameters.arm_with``

* ``arm.gravity.magnitude`` (m/s^2) or ``arm.gravity.tilt`` (rad), and ``arm.gravity.angle`` (rad):
  the in-plane gravity (g cos a, g sin a) of a base tilted by t, g = STANDARD_GRAVITY sin t.
* ``arm.links[i].viscous_modulus`` (Pa s): the material damping C_v, c = C_v J / eta (paper, after
  eq. 10), J the link's second moment, which the arm file gives (ArmParams keeps only EI).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams

FITTABLE_GRAVITY_KEYS = ("magnitude", "tilt", "angle")  # arm.gravity.<key>: m/s^2, rad, rad
STANDARD_GRAVITY = 9.80665  # m/s^2: a tilt t of the base leaves STANDARD_GRAVITY sin(t) in the plane


def gravity_start(key: str, start: ArmParams, where: str) -> float | None:
    """The start value of an ``arm.gravity.<magnitude|tilt|angle>`` key from the start arm's gravity (None: none)."""
    leaf = key.removeprefix("arm.gravity").removeprefix(".")
    if leaf not in FITTABLE_GRAVITY_KEYS:
        raise ConfigError(
            f"{where}: the gravity is fitted as arm.gravity.magnitude (m/s^2) or arm.gravity.tilt (rad), "
            "and arm.gravity.angle (rad, its direction in the plane from +x)"
        )
    g = (0.0, 0.0) if start.gravity is None else start.gravity
    magnitude = math.hypot(*g)
    if leaf == "magnitude":
        return magnitude
    if leaf == "tilt":
        if magnitude > STANDARD_GRAVITY:
            raise ConfigError(f"{where}: the start arm's gravity {magnitude:g} m/s^2 exceeds {STANDARD_GRAVITY} m/s^2 (no tilt)")
        return math.asin(magnitude / STANDARD_GRAVITY)
    return math.atan2(g[1], g[0]) if magnitude > 0 else None  # no direction to start from: give start = ...


def check_gravity(parameters: list[tuple[str, float, float]], start: ArmParams) -> None:
    """One of magnitude and tilt; a direction from the start arm or fitted; a tilt within [-pi/2, pi/2]."""
    keys = {key for key, _, _ in parameters}
    if {"arm.gravity.magnitude", "arm.gravity.tilt"} <= keys:
        raise ConfigError("parameter arm.gravity.tilt: give arm.gravity.magnitude or arm.gravity.tilt, not both")
    for key, lower, upper in parameters:
        if key == "arm.gravity.tilt" and not (-math.pi / 2 <= lower and upper <= math.pi / 2):
            raise ConfigError(f"parameter arm.gravity.tilt: bounds must lie within [-pi/2, pi/2] rad, got [{lower}, {upper}]")
    fitted = keys & {"arm.gravity.magnitude", "arm.gravity.tilt"}
    if fitted and "arm.gravity.angle" not in keys and (start.gravity is None or math.hypot(*start.gravity) == 0):
        raise ConfigError(
            f"parameter {fitted.pop()}: the start arm has no gravity to give its direction "
            "(give the arm file gravity = [g_x, g_y], or fit arm.gravity.angle as well)"
        )


def gravity_from(start: tuple[float, float] | None, values: Mapping[str, float]) -> tuple[float, float] | None:
    """The in-plane gravity (g_x, g_y), m/s^2, of fitted ``arm.gravity.*`` values over the start arm's.

    ``magnitude`` g (m/s^2) or ``tilt`` t (rad, g = STANDARD_GRAVITY sin t) and ``angle`` a (rad, from +x):
    (g cos a, g sin a); what is not fitted keeps the start arm's, which is returned as it is
    (None: a horizontal plane) when nothing is fitted.
    """
    given = {k.removeprefix("arm.gravity."): float(v) for k, v in values.items() if k.startswith("arm.gravity.")}
    if not given:
        return start
    g0 = (0.0, 0.0) if start is None else start
    magnitude = math.hypot(*g0)
    if "magnitude" in given:
        magnitude = given["magnitude"]
    elif "tilt" in given:
        magnitude = STANDARD_GRAVITY * math.sin(given["tilt"])
    angle = given.get("angle", math.atan2(g0[1], g0[0]))
    return (magnitude * math.cos(angle), magnitude * math.sin(angle))


def viscous_start(arm: ArmParams, arm_tables: list[dict], link: int, where: str) -> float:
    table = arm_tables[link - 1] if link <= len(arm_tables) else {}
    j = second_moment(tuple(float(t["second_moment"]) if "second_moment" in t else None for t in arm_tables), link, where)
    if "viscous_modulus" in table:
        return float(table["viscous_modulus"])
    # the start arm's own segments (the file's, or [simulation] segments): its coefficient c at them
    return arm.links[link - 1].damping * arm.links[link - 1].rod_length / j


def second_moment(second_moments: tuple[float | None, ...], link: int, where: str) -> float:
    """Link ``link``'s (1-based) second moment J, m^4, or a ConfigError: viscous_modulus needs it."""
    j = second_moments[link - 1] if link <= len(second_moments) else None
    if j is None:
        raise ConfigError(
            f"{where}: viscous_modulus needs the link's second_moment in the arm file (c = C_v J / eta); link {link} gives none"
        )
    return j
