"""Instruments mounted on the arm, named by the user (an arm file's ``[sensors]``; part of the results stage).

arm file ``[sensors.<name>]`` -> ``ArmParams.sensors`` -> ``ArmModel.instruments`` (mounted on the
model's bodies by ``arm.mount``) -> ``RunResult.sensors["<name>"]`` (read by ``sensors.instrument_signals``),
saved as ``sensor_<name>``.  This module holds what they are (parsed, checked) and what a mounted one is.

The URDF stays the arm alone: the instruments travel with the arm parameters and the model
built from them (``ArmModel.from_params``), not in the URDF.  An arm given as URDF text has none.

* ``Accelerometer``: the proper acceleration a - g of its mounting point (the kinematic
  acceleration minus the gravity vector), in the body frame of the rod it sits on (x along
  the rod, y across it, to the left), m/s^2, one column per axis.  A horizontal arm (no
  ``gravity``) has Pinocchio's gravity along z, normal to the plane: its x and y read no gravity.
* ``StrainGauge``: the surface strain eps = M c / EI at a station s along the link, on the
  link's right side (the left side reads -eps), with c its ``half_thickness``; M is the bending
  moment, positive for counter-clockwise curvature.  M at the chain's nodes: kappa sin(phi) of
  each pseudo-joint's spring at its node (s = k eta); at the root (s = 0) ``sensors.root_moment``
  (the clamp spring of a ``second_order`` link; in the ``paper`` layout extrapolated linearly
  from the first two pseudo-joints); at the end of a last ``second_order`` link with an end
  clamp, its spring.  Between two nodes M is linear in s; beyond the last node it is
  extrapolated linearly from the last two.
* ``Encoder``: the motor's relative angle, rad; with ``counts_per_rev`` N quantized down,
  floor(theta N / 2 pi) 2 pi / N (the count of the last edge passed, for either sign).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from flexarm_pin.errors import ConfigError

if TYPE_CHECKING:
    import pinocchio as pin

KINDS = ("accelerometer", "strain_gauge", "encoder")
KEYS = {
    "accelerometer": {"kind", "link", "position", "at", "offset", "axes"},
    "strain_gauge": {"kind", "link", "position", "half_thickness"},
    "encoder": {"kind", "motor", "counts_per_rev"},
}
UNITS = {"accelerometer": "m/s^2", "strain_gauge": "m/m", "encoder": "rad"}  # meta["units"] of sensor_<name>
AXES = ("x", "y")
_NAME = re.compile(r"[A-Za-z0-9_]+$")


@dataclass(frozen=True)
class Accelerometer:
    name: str
    link: int  # 1-based
    position: float | None  # m along the link from its hub; None: at its end (at = "tip")
    offset: float = 0.0  # m across the link (local y of the rod)
    axes: tuple[str, ...] = AXES
    kind: str = "accelerometer"


@dataclass(frozen=True)
class StrainGauge:
    name: str
    link: int
    position: float  # m from the hub
    half_thickness: float  # m, c
    kind: str = "strain_gauge"


@dataclass(frozen=True)
class Encoder:
    name: str
    motor: int
    counts_per_rev: int | None = None
    kind: str = "encoder"


Instrument = Accelerometer | StrainGauge | Encoder


def _int(t: dict, key: str, where: str) -> int:
    x = t[key]
    if isinstance(x, bool) or not isinstance(x, int):
        raise ConfigError(f"{where}.{key} must be an integer, got {x!r}")
    return x


def _real(t: dict, key: str, where: str) -> float:
    x = t[key]
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x):
        raise ConfigError(f"{where}.{key} must be a finite number, got {x!r}")
    return float(x)


def instruments_from_dict(d: Any, where: str = "sensors") -> tuple[Instrument, ...]:
    """A ``[sensors]`` table (name -> table with ``kind``) -> instruments; ValueError naming the key."""
    if not isinstance(d, dict):
        raise ConfigError(f"{where} must be a table of named sensors ([{where}.<name>])")
    out: list[Instrument] = []
    for name, t in d.items():
        w = f"{where}.{name}"
        if not _NAME.match(name):
            raise ConfigError(f"{w}: a sensor's name may hold only letters, digits and _")
        if not isinstance(t, dict):
            raise ConfigError(f"{w} must be a table")
        kind = t.get("kind")
        if kind not in KINDS:
            raise ConfigError(f"{w}.kind must be one of {', '.join(KINDS)}, got {kind!r}")
        unknown = sorted(set(t) - KEYS[kind])
        if unknown:
            raise ConfigError(f"unknown key {w}.{unknown[0]} (allowed for a {kind}: {', '.join(sorted(KEYS[kind]))})")
        for key in ("motor",) if kind == "encoder" else ("link",):
            if key not in t:
                raise ConfigError(f"{w}.{key} is missing")
        if kind == "accelerometer":
            if ("position" in t) == ("at" in t):
                raise ConfigError(f'{w}: give position (m from the hub) or at = "tip", one of them')
            if "at" in t and t["at"] != "tip":
                raise ConfigError(f'{w}.at must be "tip", got {t["at"]!r}')
            axes = t.get("axes", list(AXES))
            if not isinstance(axes, list) or not axes or any(a not in AXES for a in axes) or len(set(axes)) != len(axes):
                raise ConfigError(f'{w}.axes must be distinct axes of "x", "y", got {axes!r}')
            position = _real(t, "position", w) if "position" in t else None
            offset = _real(t, "offset", w) if "offset" in t else 0.0
            out.append(Accelerometer(name, _int(t, "link", w), position, offset, tuple(axes)))
        elif kind == "strain_gauge":
            for key in ("position", "half_thickness"):
                if key not in t:
                    raise ConfigError(f"{w}.{key} is missing")
            out.append(StrainGauge(name, _int(t, "link", w), _real(t, "position", w), _real(t, "half_thickness", w)))
        else:
            counts = _int(t, "counts_per_rev", w) if "counts_per_rev" in t else None
            out.append(Encoder(name, _int(t, "motor", w), counts))
    return tuple(out)


def instrument_to_table(s: Instrument) -> dict[str, Any]:
    """The ``[sensors.<name>]`` table that ``instruments_from_dict`` reads back to ``s``."""
    if isinstance(s, Encoder):
        return {"kind": s.kind, "motor": s.motor, **({} if s.counts_per_rev is None else {"counts_per_rev": s.counts_per_rev})}
    if isinstance(s, StrainGauge):
        return {"kind": s.kind, "link": s.link, "position": s.position, "half_thickness": s.half_thickness}
    where = {"at": "tip"} if s.position is None else {"position": s.position}
    return {"kind": s.kind, "link": s.link, **where, "offset": s.offset, "axes": list(s.axes)}


def check_instruments(instruments: tuple[Instrument, ...], links, where: str = "arm.sensors") -> None:
    """ValueError naming the key of an instrument that does not fit the arm's ``links`` (LinkParams)."""
    n = len(links)
    for s in instruments:
        w = f"{where}.{s.name}"
        if isinstance(s, Encoder):
            if not 1 <= s.motor <= n:
                raise ConfigError(f"{w}.motor must be 1 .. {n} (the arm has {n} motors), got {s.motor}")
            if s.counts_per_rev is not None and s.counts_per_rev < 1:
                raise ConfigError(f"{w}.counts_per_rev must be a positive integer, got {s.counts_per_rev}")
            continue
        if not 1 <= s.link <= n:
            raise ConfigError(f"{w}.link must be 1 .. {n} (the arm has {n} links), got {s.link}")
        link = links[s.link - 1]
        if s.position is not None and not 0.0 <= s.position <= link.length:
            raise ConfigError(f"{w}.position must lie on the link, 0 .. {link.length:g} m, got {s.position:g}")
        if isinstance(s, StrainGauge):
            if s.half_thickness <= 0:
                raise ConfigError(f"{w}.half_thickness must be positive (m), got {s.half_thickness:g}")
            if link.rigid or (link.discretization == "paper" and link.segments < 2):
                raise ConfigError(f"{w}.link: a strain gauge needs a flexible link with springs (link {s.link} has none)")


@dataclass(frozen=True)
class MountedAccelerometer:
    name: str
    joint: int  # the Pinocchio joint whose body carries the rod
    placement: pin.SE3  # the mounting point with the rod's axes, in that joint's frame
    axes: tuple[int, ...]  # 0 (x), 1 (y)


@dataclass(frozen=True)
class MountedStrainGauge:
    name: str
    springs: tuple[tuple[int, float], ...]  # (velocity index, weight): M = sum w kappa_j sin(q_j)
    scale: float  # c / EI, 1/(N m)


@dataclass(frozen=True)
class MountedEncoder:
    name: str
    v: int  # the motor's velocity index
    counts_per_rev: int | None


Mounted = MountedAccelerometer | MountedStrainGauge | MountedEncoder
