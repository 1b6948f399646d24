"""URDF generation: parameters -> URDF text (second stage of the data flow).

``arm_to_urdf`` is a pure function rendering the bodies, joints and end frames of
``model.chain.arm_chain`` (where the body layout and the lumped masses are described) with the
templates of ``urdf_templates/``.  Each pseudo-joint carries its damper in
``<dynamics damping>`` and its spring in ``<flexarm:spring stiffness>``; each end frame is a
massless link ``link{i}_end`` on a fixed joint.  ``model.mjcf`` renders the same chain for MuJoCo.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache
from pathlib import Path
from string import Template

import numpy as np

from flexarm_pin.core.templates import template_dir
from flexarm_pin.core.version import __version__
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.chain import Body, Element, EndFrame, Joint, Shape, arm_chain
from flexarm_pin.model.params import ArmParams

FLEXARM_NAMESPACE = "https://github.com/flexarm-pin/flexarm_pin/urdf"
JOINT_LIMIT = 2.0 * np.pi  # rad, informational: the dynamics never clip
EFFORT_LIMIT = 1.0e3  # N m, informational
VELOCITY_LIMIT = 1.0e3  # rad/s, informational


@cache
def _template(name: str) -> Template:
    return Template(template_dir().joinpath(f"{name}.xml").read_text())


def _num(x: float) -> str:
    """Shortest exact decimal of a float: the URDF round-trips bit for bit."""
    return repr(float(x))


def _render_body(body: Body) -> str:
    inertial = body.inertial()
    return _template("body").substitute(
        name=body.name,
        com_x=_num(inertial.com[0]),
        com_y=_num(inertial.com[1]),
        mass=_num(inertial.mass),
        ixx=_num(inertial.ixx),
        ixy=_num(inertial.ixy),
        iyy=_num(inertial.iyy),
        izz=_num(inertial.izz),
        visuals="".join(_render_shape(shape) for shape in body.shapes),
    )


def _render_shape(shape: Shape) -> str:
    """A visual: the strip as a box (thin side in the x-y bending plane, width along z), hubs and end bodies as
    cylinders, the payload as a sphere."""
    if shape.kind == "strip":
        length, thickness, width = shape.size
        return _template("visual_strip").substitute(
            half_length=_num(shape.x), length=_num(length), width=_num(width), thickness=_num(thickness)
        )
    if shape.kind == "hub":
        radius, height = shape.size
        return _template("visual_hub").substitute(radius=_num(radius), height=_num(height))
    if shape.kind == "end_body":
        radius, height = shape.size
        return _template("visual_end_body").substitute(x=_num(shape.x), y=_num(shape.y), radius=_num(radius), height=_num(height))
    (radius,) = shape.size
    return _template("visual_payload").substitute(x=_num(shape.x), y=_num(shape.y), radius=_num(radius))


def _render_joint(joint: Joint) -> str:
    spring = "" if joint.stiffness is None else _template("spring").substitute(stiffness=_num(joint.stiffness))
    return _template("joint_revolute").substitute(
        name=joint.name,
        parent=joint.parent,
        child=joint.child,
        x=_num(joint.x),
        lower=_num(-JOINT_LIMIT),
        upper=_num(JOINT_LIMIT),
        effort=_num(EFFORT_LIMIT),
        velocity=_num(VELOCITY_LIMIT),
        damping=_num(joint.damping),
        spring=spring,
    )


def _render_frame(frame: EndFrame) -> str:
    return _template("frame_end").substitute(
        name=frame.name, name_fixed=f"{frame.name}_fixed", parent=frame.parent, x=_num(frame.x)
    )


def _render(element: Element) -> str:
    if isinstance(element, Body):
        return _render_body(element)
    if isinstance(element, Joint):
        return _render_joint(element)
    return _render_frame(element)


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
    chain = arm_chain(arm)
    gravity = ""
    if chain.gravity is not None:
        gravity = _template("gravity").substitute(x=_num(chain.gravity[0]), y=_num(chain.gravity[1]))
    return _template("robot").substitute(
        gravity=gravity,
        version=__version__,
        description=chain.description,
        name=name,
        namespace=FLEXARM_NAMESPACE,
        body="".join(_render(e) for e in chain.elements).rstrip("\n"),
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
