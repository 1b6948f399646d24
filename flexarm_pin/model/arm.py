"""The arm model: URDF text -> Pinocchio model plus what the URDF declares (third stage).

The URDF is the single source of truth: springs (``<flexarm:spring>``) and
dampers (``<dynamics damping>``) are read back from it here, once.  Motors are
the joints named ``link{i}_motor``; a URDF without them (any serial robot, e.g.
example-robot-data's double pendulum) gets every joint as a motor.
"""

from __future__ import annotations

import dataclasses
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from itertools import pairwise
from pathlib import Path

import numpy as np
import pinocchio as pin

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.instruments import (
    AXES,
    Encoder,
    Instrument,
    Mounted,
    MountedAccelerometer,
    MountedEncoder,
    MountedStrainGauge,
    StrainGauge,
    check_instruments,
)
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.urdf import FLEXARM_NAMESPACE, UrdfText, arm_to_urdf

_MOTOR = re.compile(r"link(\d+)_motor$")
DATA_BYTES_PER_NV3 = 34  # resident size of a pin.Data of these chains, bytes / nv^3 (measured at nv = 100 and 198)


def _parse(urdf: str) -> ET.Element:
    try:
        return ET.fromstring(urdf.encode() if isinstance(urdf, str) else urdf)
    except ET.ParseError as e:
        raise ConfigError(f"malformed URDF: {e}") from e


def _read_gravity(root: ET.Element) -> np.ndarray | None:
    """(g_x, g_y) in m/s^2 from a ``flexarm:gravity`` element on ``<robot>``, None without one."""
    element = root.find(f"{{{FLEXARM_NAMESPACE}}}gravity")
    if element is None:
        return None
    try:
        g = np.array([float(element.attrib["x"]), float(element.attrib["y"])])
    except (KeyError, ValueError) as e:
        raise ConfigError("flexarm:gravity needs numeric x and y attributes (m/s^2)") from e
    if not np.all(np.isfinite(g)):
        raise ConfigError(f"flexarm:gravity must be finite, got {g.tolist()}")
    return g


def _read_springs(root: ET.Element) -> dict[str, float]:
    """Joint name -> spring stiffness (N m/rad) from the ``flexarm:spring`` elements."""
    springs = {}
    for joint in root.iter("joint"):
        spring = joint.find(f"{{{FLEXARM_NAMESPACE}}}spring")
        if spring is not None:
            try:
                k = float(spring.attrib["stiffness"])
            except (KeyError, ValueError) as e:
                raise ConfigError(f"joint {joint.get('name')!r}: bad flexarm:spring stiffness") from e
            if not np.isfinite(k) or k < 0:
                raise ConfigError(f"joint {joint.get('name')!r}: spring stiffness must be finite and >= 0, got {k}")
            springs[str(joint.get("name"))] = k
    return springs


@dataclass(frozen=True, eq=False)
class ArmModel:
    """Immutable arm: Pinocchio model, actuation and internal-torque constants.

    Attributes
    ----------
    model : pinocchio.Model
        Serial chain of revolute-z joints, nq = nv.
    urdf : str
        The URDF text the model was built from.
    motor_v : ndarray, (N,)
        Velocity indices of the motor joints, base to tip.
    B : ndarray, (nv, N)
        Actuation matrix: joint torques = B @ u (eq. 13 in relative coordinates).
    stiffness : ndarray, (nv,)
        Spring constants kappa (N m/rad), zero where there is no spring.
    damping : ndarray, (nv,)
        Viscous constants c (N m s) from ``<dynamics damping>``.
    end_frames : tuple[int, ...]
        Frame ids of ``link{i}_end`` (N of them; empty for a foreign URDF).
    instruments : tuple
        The arm's named sensors (``ArmParams.sensors``) mounted on its bodies
        (``instruments.mount``); empty for an arm built from URDF text.

    ``model.gravity`` holds the gravity of the plane of motion (``flexarm:gravity``),
    so every Pinocchio algorithm (ABA, RNEA, potential energy) includes it.
    """

    model: pin.Model
    urdf: str
    motor_v: np.ndarray
    B: np.ndarray
    stiffness: np.ndarray
    damping: np.ndarray
    end_frames: tuple[int, ...]
    instruments: tuple[Mounted, ...] = ()  # the arm file's [sensors], mounted on the bodies (``instruments``)

    @classmethod
    def from_urdf(cls, urdf: str) -> ArmModel:
        """Build from URDF text (not a path)."""
        root = _parse(urdf)
        springs = _read_springs(root)
        try:
            model = pin.buildModelFromXML(urdf)
        except (RuntimeError, ValueError) as e:
            raise ConfigError(f"URDF rejected by Pinocchio: {e}") from e
        gravity = _read_gravity(root)
        if gravity is not None:
            # a vertical plane of motion: gravity lies in x-y (without the element it stays
            # Pinocchio's -9.81 m/s^2 along z, normal to the plane, which does no work)
            model.gravity = pin.Motion(np.array([gravity[0], gravity[1], 0.0]), np.zeros(3))
        if model.nq != model.nv:
            raise ConfigError("only revolute/prismatic one-dof joints are supported (nq must equal nv)")
        names = list(model.names)[1:]
        motors = sorted(
            ((int(m.group(1)), j) for j, n in enumerate(names, start=1) if (m := _MOTOR.match(n))),
        )
        if motors:
            if [i for i, _ in motors] != list(range(1, len(motors) + 1)):
                raise ConfigError("motor joints must be named link1_motor .. linkN_motor")
            motor_joints = [j for _, j in motors]
        else:
            motor_joints = list(range(1, model.njoints))
        motor_v = np.array([model.joints[j].idx_v for j in motor_joints], dtype=int)
        B = np.zeros((model.nv, len(motor_v)))
        B[motor_v, np.arange(len(motor_v))] = 1.0
        stiffness = np.zeros(model.nv)
        for name, k in springs.items():
            if not model.existJointName(name):
                raise ConfigError(f"flexarm:spring on unknown joint {name!r}")
            stiffness[model.joints[model.getJointId(name)].idx_v] = k
        end_frames = []
        i = 1
        while model.existFrame(f"link{i}_end"):
            end_frames.append(model.getFrameId(f"link{i}_end"))
            i += 1
        for arr in (motor_v, B, stiffness):
            arr.setflags(write=False)
        damping = np.array(model.damping, dtype=float)
        damping.setflags(write=False)
        return cls(model, urdf, motor_v, B, stiffness, damping, tuple(end_frames))

    @classmethod
    def from_params(cls, arm: ArmParams) -> ArmModel:
        """From arm parameters; their ``sensors`` become ``instruments`` (the URDF holds the arm only)."""
        model = cls.from_urdf(arm_to_urdf(arm))
        if not arm.sensors:
            return model
        return dataclasses.replace(model, instruments=mount(model, arm.links, arm.sensors))

    @classmethod
    def from_source(cls, source: ArmParams | UrdfText) -> ArmModel:
        """From arm parameters or URDF text (``config.ArmSource``)."""
        if isinstance(source, ArmParams):
            return cls.from_params(source)
        if isinstance(source, UrdfText):
            return cls.from_urdf(source.text)
        raise ConfigError(f"an arm is ArmParams or UrdfText, got {type(source).__name__}")

    @classmethod
    def from_file(cls, path: str | Path) -> ArmModel:
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as e:
            raise ConfigError(f"cannot read URDF {path}: {e.strerror}") from e
        return cls.from_urdf(text)

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def n_motors(self) -> int:
        return len(self.motor_v)

    def create_data(self) -> pin.Data:
        """New scratch space for the model's algorithms (the Pinocchio way: one per user).

        About ``DATA_BYTES_PER_NV3`` nv^3 bytes (0.27 GB at nv = 198) and 0.2 s to build
        at that size: create one and pass it to repeated calls.  Built in place
        (``pin.Data(model)``): ``model.createData()`` returns a copy, so that for a moment
        there are two (0.5 GB more peak memory at nv = 198).
        """
        return pin.Data(self.model)

    @cached_property
    def hub_v(self) -> np.ndarray:
        """Velocity index of the joint that turns each link's hub body, (N,).

        A compliant drive's ``link{i}_drive`` (the link's side of the drive spring), else the
        motor's own joint (a rigid drive: rotor and hub are one body).  Link deflections are
        measured in the frame of the hub body.
        """
        model = self.model
        out = np.array(self.motor_v, dtype=int)
        for i in range(self.n_motors):
            name = f"link{i + 1}_drive"
            if model.existJointName(name):
                out[i] = model.joints[model.getJointId(name)].idx_v
        out.setflags(write=False)
        return out

    @cached_property
    def compliant_drives(self) -> np.ndarray:
        """Whether each motor drives its link through a drive spring (``link{i}_drive``), (N,) bool."""
        out = self.hub_v != self.motor_v
        out.setflags(write=False)
        return out

    def drive_deflection(self, q: np.ndarray) -> np.ndarray:
        """Each drive spring's deflection, hub angle minus rotor angle, (..., N), rad; 0 for a rigid drive.

        q (..., nv) relative joint angles: the drive joint's own angle is that deflection.
        """
        q = np.asarray(q, dtype=float)
        return np.where(self.compliant_drives, q[..., self.hub_v], 0.0)

    @cached_property
    def spring_v(self) -> np.ndarray:
        """Velocity indices of the joints that carry a spring."""
        return np.flatnonzero(self.stiffness)

    @cached_property
    def has_gravity(self) -> bool:
        """Whether gravity acts in the plane of motion (x-y), where it does work."""
        return bool(np.any(self.model.gravity.linear[:2] != 0.0))

    @cached_property
    def gravity_torque_scale(self) -> float:
        """Total weight in the plane times the straight arm's reach, N m: the size of gravity's
        joint torques (0 for a horizontal arm), for tolerances where they vanish (hanging at rest)."""
        weight = sum(inertia.mass for inertia in self.model.inertias) * float(np.linalg.norm(self.model.gravity.linear[:2]))
        return weight * float(np.max(np.linalg.norm(self._straight[0][:, :2], axis=1)))

    def neutral(self) -> np.ndarray:
        """The straight configuration along +x, (nv,)."""
        return np.zeros(self.nv)

    def nodes(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Origins of every joint, base to tip, then the tip frame: (nv + 1, 3), m (z = 0 in the plane).

        For the URDFs of ``urdf`` these are the nodes of the bar chain (a second-order
        link's clamp joint repeats its motor's node); ``link_slices`` cuts them per link.
        An arm without ``link{i}_end`` frames has no tip frame: (nv, 3).  ``data`` is
        scratch space (``create_data``), a new one if omitted.
        """
        data = self.create_data() if data is None else data
        pin.forwardKinematics(self.model, data, q)
        out = np.empty((self.nv + len(self.end_frames[-1:]), 3))
        for j in range(1, self.model.njoints):
            out[self.model.joints[j].idx_v] = data.oMi[j].translation
        for f in self.end_frames[-1:]:
            out[-1] = pin.updateFramePlacement(self.model, data, f).translation
        return out

    @cached_property
    def link_slices(self) -> tuple[slice, ...]:
        """Per link, the slice of ``nodes`` from its motor to its end (the next link's motor), N of them."""
        if len(self.end_frames) != self.n_motors:
            raise ConfigError("the arm has no link{i}_end frame per link (a URDF not written by flexarm_pin)")
        starts = [int(v) for v in self.motor_v] + [self.nv]
        return tuple(slice(a, b + 1) for a, b in pairwise(starts))

    def link_nodes(self, q: np.ndarray, data: pin.Data | None = None) -> list[np.ndarray]:
        """Nodes of every link, each (n_i + 1, 3), m: its joints (motor first), then its end."""
        nodes = self.nodes(q, data)
        return [nodes[s] for s in self.link_slices]

    @cached_property
    def _straight(self) -> tuple[np.ndarray, np.ndarray]:
        """``nodes`` and ``ends`` of the straight arm (``neutral``), without a Data (one is 0.27 GB at nv = 198).

        At q = 0 every joint's own motion is the identity, so each joint's placement is its
        parent's times its ``jointPlacements`` entry, and a frame's its joint's times the
        frame's placement: the products ``forwardKinematics`` and ``updateFramePlacement``
        form (``tests/test_api.py`` checks them equal).
        """
        model = self.model
        placements = [pin.SE3.Identity()]  # of the joints, universe first
        nodes = np.empty((self.nv + len(self.end_frames[-1:]), 3))
        for j in range(1, model.njoints):
            parent = model.parents[j]
            placement = model.jointPlacements[j] if parent == 0 else placements[parent] * model.jointPlacements[j]
            placements.append(placement)
            nodes[model.joints[j].idx_v] = placement.translation
        frames = [model.frames[f] for f in self.end_frames]
        ends = np.array([(placements[f.parentJoint] * f.placement).translation[:2] for f in frames]).reshape(-1, 2)
        if frames:
            nodes[-1] = (placements[frames[-1].parentJoint] * frames[-1].placement).translation
        return nodes, ends

    @cached_property
    def reach(self) -> float:
        """Distance from the base to the tip of the straight arm (l1 + ... + lN for a flexarm URDF), m.

        Without ``link{i}_end`` frames, to the last joint.
        """
        return float(np.linalg.norm(self._straight[0][-1]))

    @cached_property
    def link_lengths(self) -> tuple[float, ...]:
        """Distance from each link's start to its end in the straight arm, N values, m."""
        ends = np.vstack([np.zeros((1, 2)), self._straight[1]])
        return tuple(float(x) for x in np.linalg.norm(np.diff(ends, axis=0), axis=1))

    def ends(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """(x, y) of every link end, (N, 2), m; ``data`` as in ``nodes``."""
        data = self.create_data() if data is None else data
        pin.forwardKinematics(self.model, data, q)
        out = np.empty((len(self.end_frames), 2))
        for k, f in enumerate(self.end_frames):
            out[k] = pin.updateFramePlacement(self.model, data, f).translation[:2]
        return out

    def ends_trajectory(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Link ends along a trajectory: q (K, nv) -> (K, N, 2), m; ``data`` as in ``nodes``."""
        data = self.create_data() if data is None else data
        return np.stack([self.ends(qk, data) for qk in np.atleast_2d(q)])


# --------------------------------------------------------------------------------------
# The arm file's instruments on the model's bodies (ArmModel.from_params)
# --------------------------------------------------------------------------------------


def root_moment_springs(arm: ArmModel) -> list[list[tuple[int, float]]]:
    """Per link, the (velocity index, weight) of the springs whose weighted kappa sin(phi) is its root moment
    (module docstring); empty for a rigid link.  ``linearize`` differentiates the same sum."""
    model = arm.model
    out = []
    for i in range(1, arm.n_motors + 1):

        def v_of(name):
            return model.joints[model.getJointId(name)].idx_v if model.existJointName(name) else None

        clamp, first, second = v_of(f"link{i}_clamp"), v_of(f"link{i}_joint1"), v_of(f"link{i}_joint2")
        if clamp is not None:
            out.append([(clamp, 1.0)])
        elif first is not None and second is not None:
            out.append([(first, 2.0), (second, -1.0)])
        elif first is not None:
            out.append([(first, 1.0)])
        else:
            out.append([])
    return out


def _moment_nodes(arm: ArmModel, i: int, link) -> list[tuple[float, dict[int, float]]]:
    """(s, {velocity index: weight}) of the nodes of link i (1-based) where M is known (module docstring)."""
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
