"""Instruments mounted on the arm, named by the user (an arm file's ``[sensors]``; part of the results stage).

arm file ``[sensors.<name>]`` -> ``ArmParams.sensors`` -> ``ArmModel.instruments`` (mounted on the
model's bodies by ``mount``) -> ``RunResult.sensors["<name>"]``, saved as ``sensor_<name>``.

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

import numpy as np

from flexarm_pin.errors import ConfigError

if TYPE_CHECKING:
    import pinocchio as pin

    from flexarm_pin.model.arm import ArmModel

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


def _moment_nodes(arm: ArmModel, i: int, link) -> list[tuple[float, dict[int, float]]]:
    """(s, {velocity index: weight}) of the nodes of link i (1-based) where M is known (module docstring)."""
    from flexarm_pin.model.sensors import root_moment_springs

    model = arm.model

    def v_of(name: str) -> int | None:
        return model.joints[model.getJointId(name)].idx_v if model.existJointName(name) else None

    eta = link.rod_length
    nodes = [(0.0, dict(root_moment_springs(arm)[i - 1]))]
    for k in range(1, link.segments):
        j = v_of(f"link{i}_joint{k}")
        if j is not None:
            nodes.append((k * eta, {j: 1.0}))
    end = v_of(f"link{i}_end_clamp")
    if end is not None:
        nodes.append((link.length, {end: 1.0}))
    return nodes


def _interpolated(nodes: list[tuple[float, dict[int, float]]], s: float) -> tuple[tuple[int, float], ...]:
    """The springs' weights of M(s), linear between the neighbouring nodes (beyond the last: the last two)."""
    if len(nodes) == 1:
        return tuple(nodes[0][1].items())
    b = next((k for k in range(1, len(nodes)) if s <= nodes[k][0]), len(nodes) - 1)
    (sa, ma), (sb, mb) = nodes[b - 1], nodes[b]
    t = (s - sa) / (sb - sa)
    weights: dict[int, float] = {}
    for m, f in ((ma, 1.0 - t), (mb, t)):
        for j, w in m.items():
            weights[j] = weights.get(j, 0.0) + f * w
    return tuple(weights.items())


def mount(arm: ArmModel, links, instruments: tuple[Instrument, ...]) -> tuple[Mounted, ...]:
    """The instruments on the bodies of ``arm`` (built by ``urdf.arm_to_urdf`` from ``links``)."""
    import pinocchio as pin  # not needed to read an arm file

    check_instruments(instruments, links)
    model = arm.model
    out: list[Mounted] = []
    for s in instruments:
        if isinstance(s, Encoder):
            out.append(MountedEncoder(s.name, int(arm.motor_v[s.motor - 1]), s.counts_per_rev))
            continue
        link = links[s.link - 1]
        position = link.length if s.position is None else s.position
        if isinstance(s, StrainGauge):
            springs = _interpolated(_moment_nodes(arm, s.link, link), position)
            out.append(MountedStrainGauge(s.name, springs, s.half_thickness / link.EI))
            continue
        eta = link.length if link.rigid else link.rod_length
        n_rods = 1 if link.rigid else link.segments
        k = min(n_rods, int(position // eta) + 1)
        frame = model.frames[model.getFrameId(f"link{s.link}_rod{k}", pin.FrameType.BODY)]
        point = pin.SE3(np.eye(3), np.array([position - (k - 1) * eta, s.offset, 0.0]))
        out.append(MountedAccelerometer(s.name, frame.parentJoint, frame.placement * point, tuple(AXES.index(a) for a in s.axes)))
    return tuple(out)


def units(arm: ArmModel) -> dict[str, str]:
    """``meta["units"]`` entries of the arm's instruments: ``sensor_<name>`` -> unit."""
    kinds = {MountedAccelerometer: "accelerometer", MountedStrainGauge: "strain_gauge", MountedEncoder: "encoder"}
    return {f"sensor_{m.name}": UNITS[kinds[type(m)]] for m in arm.instruments}


def axes_labels(arm: ArmModel) -> dict[str, list[str]]:
    """The axes of each accelerometer, ``sensor_<name>`` -> ["x", "y"] (``meta["sensor_axes"]``)."""
    return {f"sensor_{m.name}": [AXES[a] for a in m.axes] for m in arm.instruments if isinstance(m, MountedAccelerometer)}


def instrument_signals(
    arm: ArmModel, q: np.ndarray, v: np.ndarray, a: np.ndarray, data: pin.Data | None = None
) -> dict[str, np.ndarray]:
    """Every instrument's reading of samples q, v, a (K, nv): name -> (K,) or (K, n_axes).

    Accelerometers by Pinocchio's kinematics, one ``forwardKinematics(q, v, a)`` per sample:
    the joint's spatial velocity and acceleration moved to the mounting point, plus the
    omega x v term (the classical acceleration), minus gravity, all in the rod's axes.
    """
    import pinocchio as pin

    q, v, a = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (q, v, a))
    out: dict[str, np.ndarray] = {}
    accelerometers = [m for m in arm.instruments if isinstance(m, MountedAccelerometer)]
    for m in arm.instruments:
        if isinstance(m, MountedStrainGauge):
            moment = sum((w * arm.stiffness[j] * np.sin(q[:, j]) for j, w in m.springs), np.zeros(q.shape[0]))
            out[m.name] = m.scale * moment
        elif isinstance(m, MountedEncoder):
            theta = q[:, m.v].copy()
            if m.counts_per_rev is not None:
                step = 2.0 * math.pi / m.counts_per_rev
                theta = np.floor(theta / step) * step
            out[m.name] = theta
    if accelerometers:
        model = arm.model
        data = arm.create_data() if data is None else data
        g = model.gravity.linear
        readings = {m.name: np.empty((q.shape[0], len(m.axes))) for m in accelerometers}
        for s in range(q.shape[0]):
            pin.forwardKinematics(model, data, q[s], v[s], a[s])
            for m in accelerometers:
                vp = m.placement.actInv(data.v[m.joint])
                ap = m.placement.actInv(data.a[m.joint])
                rotation = data.oMi[m.joint].rotation @ m.placement.rotation
                proper = ap.linear + np.cross(vp.angular, vp.linear) - rotation.T @ g
                readings[m.name][s] = proper[list(m.axes)]
        out.update(readings)
    return {m.name: out[m.name] for m in arm.instruments}
