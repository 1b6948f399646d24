"""URDF generation: parameters -> URDF text (second stage of the data flow).

``arm_to_urdf`` is a pure function rendering the templates of ``urdf_templates/``.
Body layout, base to tip, for link i with n rods of length eta:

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
that the URDF's total mass is the arm's.  A massless frame ``link{i}_end`` marks
the end node of every link.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from string import Template

import numpy as np

from flexarm_pin import __version__
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import ArmParams, LinkParams

FLEXARM_NAMESPACE = "https://github.com/flexarm-pin/flexarm_pin/urdf"
HUB_RADIUS = 0.03  # m, visual only
HUB_HEIGHT = 0.04  # m, visual only
PAYLOAD_RADIUS = 0.02  # m, visual only
JOINT_LIMIT = 2.0 * np.pi  # rad, informational: the dynamics never clip
EFFORT_LIMIT = 1.0e3  # N m, informational
VELOCITY_LIMIT = 1.0e3  # rad/s, informational


@cache
def _template(name: str) -> Template:
    return Template(template_dir().joinpath(f"{name}.xml").read_text())


def template_dir():
    """The templates beside the imported package: in a source checkout the top-level
    folder itself (even when another checkout is installed editable), else the installed
    ``flexarm_pin.urdf_templates`` (the wheel maps the top-level folder there)."""
    checkout = Path(__file__).resolve().parents[2] / "urdf_templates"
    if (checkout / "robot.xml").is_file():
        return checkout
    return resources.files("flexarm_pin.urdf_templates")


def _num(x: float) -> str:
    """Shortest exact decimal of a float: the URDF round-trips bit for bit."""
    return repr(float(x))


Masses = tuple[tuple[float, float, float], ...]  # (kg, x in m, y in m) of point masses


@dataclass(frozen=True)
class _Body:
    """One rigid body in the plane: point masses, a uniform rod along x and a rotary inertia about z."""

    name: str
    masses: Masses
    rotor_inertia: float  # kg m^2, about z (a thin disc: half of it about x and y)
    visuals: str
    rod: tuple[float, float] = (0.0, 0.0)  # (kg, m): a uniform thin rod from x = 0 to x = length

    def render(self) -> str:
        rod_mass, rod_length = self.rod
        m = np.array([mi for mi, _, _ in self.masses] + [rod_mass])
        x = np.array([xi for _, xi, _ in self.masses] + [rod_length / 2])
        y = np.array([yi for _, _, yi in self.masses] + [0.0])
        mass = m.sum()
        com_x, com_y = float(m @ x / mass), float(m @ y / mass)
        dx, dy = x - com_x, y - com_y
        rod_own = rod_mass * rod_length**2 / 12.0  # about its centre, for axes normal to it
        ixx = float(m @ dy**2) + self.rotor_inertia / 2
        iyy = float(m @ dx**2) + rod_own + self.rotor_inertia / 2
        return _template("body").substitute(
            name=self.name,
            com_x=_num(com_x),
            com_y=_num(com_y),
            mass=_num(mass),
            ixx=_num(ixx),
            ixy=_num(-float(m @ (dx * dy))),
            iyy=_num(iyy),
            izz=_num(ixx + iyy),
            visuals=self.visuals,
        )


def _joint(name: str, parent: str, child: str, x: float, *, damping: float, stiffness: float | None) -> str:
    spring = "" if stiffness is None else _template("spring").substitute(stiffness=_num(stiffness))
    return _template("joint_revolute").substitute(
        name=name,
        parent=parent,
        child=child,
        x=_num(x),
        lower=_num(-JOINT_LIMIT),
        upper=_num(JOINT_LIMIT),
        effort=_num(EFFORT_LIMIT),
        velocity=_num(VELOCITY_LIMIT),
        damping=_num(damping),
        spring=spring,
    )


def _strip(link: LinkParams) -> str:
    """The rod as a box: thin side (thickness) in the x-y bending plane, width along z (J = w t^3 / 12)."""
    eta = link.rod_length
    return _template("visual_strip").substitute(
        half_length=_num(eta / 2), length=_num(eta), width=_num(link.width), thickness=_num(link.thickness)
    )


def _hub_visual() -> str:
    return _template("visual_hub").substitute(radius=_num(HUB_RADIUS), height=_num(HUB_HEIGHT))


def _end_frame(i: int, parent: str, x: float) -> str:
    """The massless frame ``link{i}_end`` at x on body ``parent``."""
    return _template("frame_end").substitute(name=f"link{i}_end", name_fixed=f"link{i}_end_fixed", parent=parent, x=_num(x))


def _payload_parts(payload, x_end: float) -> tuple[Masses, float, str]:
    """The payload's point mass, rotor inertia and visual on a body whose frame ends at x_end."""
    along, across = payload.offset
    x, y = x_end + along, across
    visual = ""
    if payload.mass > 0:
        visual = _template("visual_payload").substitute(x=_num(x), y=_num(y), radius=_num(PAYLOAD_RADIUS))
    return ((payload.mass, x, y),), payload.inertia, visual


def _end_body_parts(link: LinkParams, x_end: float) -> tuple[Masses, float, str]:
    """The link's end body (point mass, rotor inertia, visual) on a body whose frame ends at x_end; none if absent.

    Merged into that body's inertial like the payload: a fixed joint to a body of its own would
    be merged back by Pinocchio anyway, and would add names to the URDF for no physics.
    """
    body = link.end_body
    if body is None:
        return (), 0.0, ""
    along, across = body.offset
    x, y = x_end + along, across
    visual = _template("visual_end_body").substitute(x=_num(x), y=_num(y), radius=_num(HUB_RADIUS), height=_num(HUB_HEIGHT))
    return ((body.mass, x, y),), body.inertia, visual


def _end_parts(link: LinkParams, payload, last: bool, x_end: float) -> tuple[Masses, float, str]:
    """What rides on the body at the end of a link: its end body, and the payload if it is the last link."""
    masses, rotor, visual = _end_body_parts(link, x_end)
    if last:
        p_masses, p_rotor, p_visual = _payload_parts(payload, x_end)
        masses, rotor, visual = masses + p_masses, rotor + p_rotor, visual + p_visual
    return masses, rotor, visual


def _rigid_link_parts(i: int, link: LinkParams, parent: str, x_parent: float, payload, last: bool) -> list[str]:
    """URDF elements of a rigid link: one body ``link{i}_rod1`` (uniform rod, hub, payload if last)."""
    body = f"link{i}_rod1"
    masses: Masses = ((link.hub_mass, 0.0, 0.0),)
    rotor, visuals = link.hub_inertia, _hub_visual() + _strip(link)
    if last or link.end_body is not None:
        e_masses, e_rotor, e_visual = _end_parts(link, payload, last, link.length)
        masses, rotor, visuals = masses + e_masses, rotor + e_rotor, visuals + e_visual
    return [
        _joint(f"link{i}_motor", parent, body, x_parent, damping=0.0, stiffness=None),
        _Body(body, masses, rotor, visuals, rod=(link.mass, link.length)).render(),
        _end_frame(i, body, link.length),
    ]


def _link_parts(i: int, link: LinkParams, parent: str, x_parent: float, payload, last: bool) -> list[str]:
    """URDF elements of link i (1-based), attached at x_parent on body ``parent``."""
    if link.rigid:
        return _rigid_link_parts(i, link, parent, x_parent, payload, last)
    eta = link.rod_length
    end_clamp = _end_clamped(link, payload, last)
    nodes = link.node_masses
    parts = []
    start = ((link.hub_mass, 0.0, 0.0), (nodes[0], 0.0, 0.0))
    if link.discretization == "second_order":
        hub = f"link{i}_hub"
        parts.append(_joint(f"link{i}_motor", parent, hub, x_parent, damping=0.0, stiffness=None))
        parts.append(_Body(hub, start, link.hub_inertia, _hub_visual()).render())
        parts.append(
            _joint(f"link{i}_clamp", hub, f"link{i}_rod1", 0.0, damping=link.clamp_damping, stiffness=link.clamp_stiffness)
        )
        first_masses: Masses = ()
        first_rotor, first_visual = 0.0, ""
    else:
        parts.append(_joint(f"link{i}_motor", parent, f"link{i}_rod1", x_parent, damping=0.0, stiffness=None))
        first_masses, first_rotor, first_visual = start, link.hub_inertia, _hub_visual()
    for k in range(1, link.segments + 1):
        masses: Masses = ((nodes[k], eta, 0.0),)
        rotor = 0.0
        visuals = _strip(link)
        if k == 1:
            masses = first_masses + masses
            rotor += first_rotor
            visuals = first_visual + visuals
        if k == link.segments and (last or link.end_body is not None) and not end_clamp:
            e_masses, e_rotor, e_visual = _end_parts(link, payload, last, eta)
            masses, rotor, visuals = masses + e_masses, rotor + e_rotor, visuals + e_visual
        parts.append(_Body(f"link{i}_rod{k}", masses, rotor, visuals).render())
        if k < link.segments:
            parts.append(
                _joint(
                    f"link{i}_joint{k}",
                    f"link{i}_rod{k}",
                    f"link{i}_rod{k + 1}",
                    eta,
                    damping=link.damping,
                    stiffness=link.spring_stiffness,
                )
            )
    last_rod = f"link{i}_rod{link.segments}"
    parts.append(_end_frame(i, last_rod, eta))
    if end_clamp:
        tip = f"link{i}_tip"
        parts.append(_joint(f"link{i}_end_clamp", last_rod, tip, eta, damping=link.clamp_damping, stiffness=link.clamp_stiffness))
        e_masses, e_rotor, e_visual = _end_parts(link, payload, last, 0.0)
        parts.append(_Body(tip, e_masses, e_rotor, e_visual).render())
    return parts


def _end_clamped(link: LinkParams, payload, last: bool) -> bool:
    """Whether the link ends in a clamp spring to a body of its own (second-order chain).

    Only the last link, and only when the payload or the link's end body has an inertia:
    they then turn with the beam's end section, as the hub does at its start.  An elbow gets
    no end clamp: the next motor's stator would be a body without inertia (the model
    has none for it), which makes the chain singular; the elbow junction stays first
    order (docs/model.md).
    """
    return not link.rigid and link.discretization == "second_order" and last and (payload.inertia > 0 or _end_inertia(link) > 0)


def _end_inertia(link: LinkParams) -> float:
    return 0.0 if link.end_body is None else link.end_body.inertia


def arm_to_urdf(arm: ArmParams, *, name: str = "flexarm") -> str:
    """Render the URDF of ``arm``.

    Parameters
    ----------
    arm : ArmParams
        The arm; every link may differ.
    name : str
        The ``<robot>`` name.

    Returns
    -------
    str
        URDF text loadable by urdfdom and ``pinocchio.buildModelFromXML``.
        Pseudo-joints carry ``<dynamics damping>`` (N m s) and
        ``<flexarm:spring stiffness>`` (N m/rad).
    """
    parts: list[str] = []
    parent, x_parent = "base", 0.0
    for i, link in enumerate(arm.links, start=1):
        parts += _link_parts(i, link, parent, x_parent, arm.payload, last=i == arm.n_links)
        parent, x_parent = f"link{i}_rod{link.segments}", link.rod_length
    rods = "x".join("rigid" if l.rigid else str(l.segments) for l in arm.links)
    gravity = ""
    if arm.gravity is not None:
        gravity = _template("gravity").substitute(x=_num(arm.gravity[0]), y=_num(arm.gravity[1]))
    return _template("robot").substitute(
        gravity=gravity,
        version=__version__,
        description=f"{arm.n_links}-link Hencky bar-chain arm, {rods} rods",
        name=name,
        namespace=FLEXARM_NAMESPACE,
        body="".join(parts).rstrip("\n"),
    )


@dataclass(frozen=True)
class UrdfText:
    """An arm given as URDF text rather than parameters (a scenario's ``urdf = "arm.urdf"``).

    ``ArmParams | UrdfText`` is how a scenario names its arm (``config.ArmSource``);
    ``model.ArmModel.from_source`` builds either.
    """

    text: str  # the URDF document
    path: Path | None = None  # where it was read from, if anywhere (for messages and metadata)

    def __post_init__(self) -> None:
        if not isinstance(self.text, str) or not self.text.strip():
            raise ConfigError(f"UrdfText.text must be a non-empty string (URDF {self.path or 'text'})")
