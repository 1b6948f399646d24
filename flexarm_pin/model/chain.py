"""The arm as a chain of rigid bodies and joints: what the URDF and MJCF writers render.

parameters -> (this module) bodies, joints, end frames -> URDF text (``model.urdf``) or MJCF text (``model.mjcf``)

``arm_chain`` is a pure function of the parameters.  Body layout, base to tip, for link i
with n rods of length eta:

* ``paper`` discretization: bodies ``link{i}_rod1 .. link{i}_rod{n}``; joint
  ``link{i}_motor`` drives rod 1 (which carries the hub, eq. 7), pseudo-joints
  ``link{i}_joint{k}`` (k = 1 .. n-1) join rod k to rod k+1 at its end node.
* ``second_order`` discretization: a body ``link{i}_hub`` driven by the motor,
  then a spring joint ``link{i}_clamp`` (2 EI / eta) to rod 1; at the end, a spring
  joint ``link{i}_end_clamp`` (2 EI / eta) to a body ``link{i}_tip`` carrying the
  payload and the link's end body (last link, payload or end body with inertia only).

Lumped masses (eq. 6 and docs/model.md): every rod carries the mass of its end node
at x = eta; the start node of a link, its hub mass m_h and rotor inertia J_h sit
at the origin of the link's first body; the payload (eq. 8) at the tip.  A link's
end body (a motor housing bolted to its end) is merged into the inertial of its last
rod (of ``link{i}_tip`` when there is an end clamp), at its offset from the end node.  The
start node of link 1 is on the fixed base axis and does nothing, but is kept so
that the chain's total mass is the arm's.  A massless frame ``link{i}_end`` marks
the end node of every link.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

BASE = "base"  # the fixed body the first motor turns on
HUB_RADIUS = 0.03  # m, visual only
HUB_HEIGHT = 0.04  # m, visual only
PAYLOAD_RADIUS = 0.02  # m, visual only

Masses = tuple[tuple[float, float, float], ...]  # (kg, x in m, y in m) of point masses


@dataclass(frozen=True)
class Shape:
    """A visual shape of a body (no mass: the body's inertial is its ``masses``, ``rod`` and rotor).

    ``kind`` is ``"strip"`` (a box from x - length / 2 to x + length / 2, ``size`` =
    (length, thickness, width): thickness in the bending plane, width along z), ``"hub"``
    or ``"end_body"`` (a cylinder about z, ``size`` = (radius, height)) or ``"payload"``
    (a sphere, ``size`` = (radius,)); centred at (x, y) in the body frame, m.
    """

    kind: str
    x: float  # m
    y: float  # m
    size: tuple[float, ...]  # m


@dataclass(frozen=True)
class Inertial:
    """A body's mass, centre of mass and inertia tensor about it, in the body frame (planar: no xz, yz terms)."""

    mass: float  # kg
    com: tuple[float, float]  # m, (x, y)
    ixx: float  # kg m^2
    iyy: float  # kg m^2
    izz: float  # kg m^2
    ixy: float  # kg m^2, the tensor's off-diagonal entry (minus the product of inertia)


@dataclass(frozen=True)
class Body:
    """One rigid body in the plane: point masses, a uniform rod along x and a rotary inertia about z."""

    name: str
    masses: Masses
    rotor_inertia: float  # kg m^2, about z (a thin disc: half of it about x and y)
    shapes: tuple[Shape, ...]
    rod: tuple[float, float] = (0.0, 0.0)  # (kg, m): a uniform thin rod from x = 0 to x = length

    def inertial(self) -> Inertial:
        """The mass, centre of mass and inertia tensor of the point masses, rod and rotor together."""
        rod_mass, rod_length = self.rod
        m = np.array([mi for mi, _, _ in self.masses] + [rod_mass])
        x = np.array([xi for _, xi, _ in self.masses] + [rod_length / 2])
        y = np.array([yi for _, _, yi in self.masses] + [0.0])
        mass = m.sum()
        # a body of inertia only (a massless payload with an inertia on the end clamp): its centre at the origin
        com_x, com_y = (float(m @ x / mass), float(m @ y / mass)) if mass > 0 else (0.0, 0.0)
        dx, dy = x - com_x, y - com_y
        rod_own = rod_mass * rod_length**2 / 12.0  # about its centre, for axes normal to it
        ixx = float(m @ dy**2) + self.rotor_inertia / 2
        iyy = float(m @ dx**2) + rod_own + self.rotor_inertia / 2
        return Inertial(float(mass), (com_x, com_y), ixx, iyy, ixx + iyy, -float(m @ (dx * dy)))


@dataclass(frozen=True)
class Joint:
    """A revolute joint about z at x on its parent body: a motor, a pseudo-joint or a clamp spring."""

    name: str
    parent: str
    child: str
    x: float  # m, along the parent body
    damping: float  # N m s
    stiffness: float | None  # N m/rad; None for a motor (no spring)


@dataclass(frozen=True)
class EndFrame:
    """The massless frame ``link{i}_end`` at x on body ``parent``: the end node of link i."""

    name: str
    parent: str
    x: float  # m


Element = Body | Joint | EndFrame


@dataclass(frozen=True)
class Chain:
    """The arm's bodies, joints and end frames, base to tip, each body after the joint that moves it."""

    elements: tuple[Element, ...]
    gravity: tuple[float, float] | None  # m/s^2 in the plane of motion; None: a horizontal plane
    description: str  # e.g. "2-link Hencky bar-chain arm, 10x10 rods"

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(e for e in self.elements if isinstance(e, Joint))


def _strip(link: LinkParams) -> Shape:
    eta = link.rod_length
    return Shape("strip", eta / 2, 0.0, (eta, link.thickness, link.width))


def _hub() -> Shape:
    return Shape("hub", 0.0, 0.0, (HUB_RADIUS, HUB_HEIGHT))


Parts = tuple[Masses, float, tuple[Shape, ...]]  # point masses, rotor inertia, shapes


def _payload_parts(payload: PayloadParams, x_end: float) -> Parts:
    """The payload's point mass, rotor inertia and shape on a body whose frame ends at x_end."""
    along, across = payload.offset
    x, y = x_end + along, across
    shapes = (Shape("payload", x, y, (PAYLOAD_RADIUS,)),) if payload.mass > 0 else ()
    return ((payload.mass, x, y),), payload.inertia, shapes


def _end_body_parts(link: LinkParams, x_end: float) -> Parts:
    """The link's end body (point mass, rotor inertia, shape) on a body whose frame ends at x_end; none if absent.

    Merged into that body's inertial like the payload: a fixed joint to a body of its own would
    be merged back by Pinocchio anyway, and would add names for no physics.
    """
    body = link.end_body
    if body is None:
        return (), 0.0, ()
    along, across = body.offset
    x, y = x_end + along, across
    return ((body.mass, x, y),), body.inertia, (Shape("end_body", x, y, (HUB_RADIUS, HUB_HEIGHT)),)


def _end_parts(link: LinkParams, payload: PayloadParams, last: bool, x_end: float) -> Parts:
    """What rides on the body at the end of a link: its end body, and the payload if it is the last link."""
    masses, rotor, shapes = _end_body_parts(link, x_end)
    if last:
        p_masses, p_rotor, p_shapes = _payload_parts(payload, x_end)
        masses, rotor, shapes = masses + p_masses, rotor + p_rotor, shapes + p_shapes
    return masses, rotor, shapes


def _rigid_link(i: int, link: LinkParams, parent: str, x_parent: float, payload: PayloadParams, last: bool) -> list[Element]:
    """A rigid link: one body ``link{i}_rod1`` (uniform rod, hub, payload if last)."""
    body = f"link{i}_rod1"
    masses: Masses = ((link.hub_mass, 0.0, 0.0),)
    rotor = link.hub_inertia
    shapes: tuple[Shape, ...] = (_hub(), _strip(link))
    if last or link.end_body is not None:
        e_masses, e_rotor, e_shapes = _end_parts(link, payload, last, link.length)
        masses, rotor, shapes = masses + e_masses, rotor + e_rotor, shapes + e_shapes
    return [
        Joint(f"link{i}_motor", parent, body, x_parent, damping=0.0, stiffness=None),
        Body(body, masses, rotor, shapes, rod=(link.mass, link.length)),
        EndFrame(f"link{i}_end", body, link.length),
    ]


def _link(i: int, link: LinkParams, parent: str, x_parent: float, payload: PayloadParams, last: bool) -> list[Element]:
    """The elements of link i (1-based), attached at x_parent on body ``parent``."""
    if link.rigid:
        return _rigid_link(i, link, parent, x_parent, payload, last)
    eta = link.rod_length
    end_clamp = end_clamped(link, payload, last)
    nodes = link.node_masses
    parts: list[Element] = []
    start = ((link.hub_mass, 0.0, 0.0), (nodes[0], 0.0, 0.0))
    if link.discretization == "second_order":
        hub = f"link{i}_hub"
        parts.append(Joint(f"link{i}_motor", parent, hub, x_parent, damping=0.0, stiffness=None))
        parts.append(Body(hub, start, link.hub_inertia, (_hub(),)))
        parts.append(
            Joint(f"link{i}_clamp", hub, f"link{i}_rod1", 0.0, damping=link.clamp_damping, stiffness=link.clamp_stiffness)
        )
        first_masses: Masses = ()
        first_shapes: tuple[Shape, ...] = ()
        first_rotor = 0.0
    else:
        parts.append(Joint(f"link{i}_motor", parent, f"link{i}_rod1", x_parent, damping=0.0, stiffness=None))
        first_masses, first_rotor, first_shapes = start, link.hub_inertia, (_hub(),)
    for k in range(1, link.segments + 1):
        masses: Masses = ((nodes[k], eta, 0.0),)
        rotor = 0.0
        shapes: tuple[Shape, ...] = (_strip(link),)
        if k == 1:
            masses = first_masses + masses
            rotor += first_rotor
            shapes = first_shapes + shapes
        if k == link.segments and (last or link.end_body is not None) and not end_clamp:
            e_masses, e_rotor, e_shapes = _end_parts(link, payload, last, eta)
            masses, rotor, shapes = masses + e_masses, rotor + e_rotor, shapes + e_shapes
        parts.append(Body(f"link{i}_rod{k}", masses, rotor, shapes))
        if k < link.segments:
            parts.append(
                Joint(
                    f"link{i}_joint{k}",
                    f"link{i}_rod{k}",
                    f"link{i}_rod{k + 1}",
                    eta,
                    damping=link.damping,
                    stiffness=link.spring_stiffness,
                )
            )
    last_rod = f"link{i}_rod{link.segments}"
    parts.append(EndFrame(f"link{i}_end", last_rod, eta))
    if end_clamp:
        tip = f"link{i}_tip"
        parts.append(Joint(f"link{i}_end_clamp", last_rod, tip, eta, damping=link.clamp_damping, stiffness=link.clamp_stiffness))
        e_masses, e_rotor, e_shapes = _end_parts(link, payload, last, 0.0)
        parts.append(Body(tip, e_masses, e_rotor, e_shapes))
    return parts


def end_clamped(link: LinkParams, payload: PayloadParams, last: bool) -> bool:
    """Whether the link ends in a clamp spring to a body of its own (second-order chain).

    Only the last link, and only when the payload or the link's end body has an inertia:
    they then turn with the beam's end section, as the hub does at its start.  An elbow gets
    no end clamp: the next motor's stator would be a body without inertia (the model
    has none for it), which makes the chain singular; the elbow junction stays first
    order (docs/model.md).
    """
    end_inertia = 0.0 if link.end_body is None else link.end_body.inertia
    return not link.rigid and link.discretization == "second_order" and last and (payload.inertia > 0 or end_inertia > 0)


def arm_chain(arm: ArmParams) -> Chain:
    """The bodies, joints and end frames of ``arm``, base to tip.

    Parameters
    ----------
    arm : ArmParams

    Returns
    -------
    Chain
        Joints carry their damping (N m s) and spring stiffness (N m/rad, None for the
        motors); bodies their point masses, rod and rotor inertia (``Body.inertial``).
    """
    if not isinstance(arm, ArmParams):
        raise ConfigError(f"arm must be an ArmParams, got {type(arm).__name__}")
    elements: list[Element] = []
    parent, x_parent = BASE, 0.0
    for i, link in enumerate(arm.links, start=1):
        elements += _link(i, link, parent, x_parent, arm.payload, last=i == arm.n_links)
        parent, x_parent = f"link{i}_rod{link.segments}", link.rod_length
    rods = "x".join("rigid" if l.rigid else str(l.segments) for l in arm.links)
    return Chain(tuple(elements), arm.gravity, f"{arm.n_links}-link Hencky bar-chain arm, {rods} rods")
