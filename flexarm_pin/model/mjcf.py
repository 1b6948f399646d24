"""MJCF generation: parameters -> MuJoCo's XML (beside the URDF of ``model.urdf``, from the same ``model.chain``).

``arm_to_mjcf`` renders the bodies, joints and end frames of ``model.chain.arm_chain`` as MJCF:
every joint of the chain a hinge about z carrying its spring (``stiffness``, ``springref``
at the straight rest angle 0) and damper (``damping``) in the child body it moves; every
body its exact inertial (point masses, rod and rotor inertia, payload and end bodies merged
as in the URDF); every end frame a site ``link{i}_end``; a ``motor`` actuator per motor
joint, its control the motor torque in N m.  The arm's gravity becomes ``<option
gravity>``, a horizontal arm's the -9.81 m/s^2 along z that does no work on z hinges.

What MuJoCo does not express, and what the export does instead (docs/mjcf.md): its joint
springs are linear, -kappa (q - springref), where eq. 9 gives -kappa sin q (a difference
of kappa q^3 / 6); motor friction (eq. 14) and cogging (eq. 15) are scenario disturbances,
not part of the arm file, and are left out; the hub inertia is part of the first body's
inertial, not MuJoCo's ``armature`` (which would add it to the motor's own rate only).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

from flexarm_pin.core.version import __version__
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.chain import BASE, Body, EndFrame, Joint, Shape, arm_chain
from flexarm_pin.model.params import ArmParams, check_real

HORIZONTAL_GRAVITY = (0.0, 0.0, -9.81)  # m/s^2: normal to the plane of motion (Pinocchio's default), no work on z hinges
# MuJoCo rejects a moving body whose mass or principal inertia is below 1e-15 (mjMINVAL); a rod
# carrying one node mass on its axis has none about its centre of mass.  The compiler raises
# such values to this bound: 1e-14 kg m^2 beside entries of the mass matrix of 1e-4 kg m^2
# (2 x 10 rods) to 1e-7 kg m^2 (2 x 99 rods), below 1e-7 of them.
INERTIA_BOUND = 1e-14  # kg m^2 and kg
INTEGRATOR = "implicitfast"  # the pseudo-joint dampers implicit: a stiff chain needs that (docs/mjcf.md)
MATERIALS = {"strip": "0.20 0.45 0.80 1.0", "hub": "0.25 0.25 0.25 1.0", "payload": "0.85 0.33 0.10 1.0"}


def _num(x: float) -> str:
    """Shortest exact decimal of a float: the file round-trips bit for bit."""
    return repr(float(x))


def _nums(*xs: float) -> str:
    return " ".join(_num(x) for x in xs)


def _add_shape(body: ET.Element, shape: Shape, owner: str) -> None:
    """A visual geom (no contact, no mass: the body's ``<inertial>`` holds its mass)."""
    pos = _nums(shape.x, shape.y, 0.0)
    if shape.kind == "strip":
        length, thickness, width = shape.size
        ET.SubElement(body, "geom", type="box", pos=pos, size=_nums(length / 2, thickness / 2, width / 2), material="strip")
    elif shape.kind in ("hub", "end_body"):
        radius, height = shape.size
        attrib = {"name": f"{owner}_end_body"} if shape.kind == "end_body" else {}
        ET.SubElement(body, "geom", attrib, type="cylinder", pos=pos, size=_nums(radius, height / 2), material="hub")
    else:
        (radius,) = shape.size
        ET.SubElement(body, "geom", name="payload", type="sphere", pos=pos, size=_num(radius), material="payload")


def _fill_body(element: ET.Element, body: Body) -> None:
    inertial = body.inertial()
    ET.SubElement(
        element,
        "inertial",
        pos=_nums(*inertial.com, 0.0),
        mass=_num(inertial.mass),
        fullinertia=_nums(inertial.ixx, inertial.iyy, inertial.izz, inertial.ixy, 0.0, 0.0),
    )
    owner = body.name.split("_")[0]  # link{i}
    for shape in body.shapes:
        _add_shape(element, shape, owner)


def arm_to_mjcf(arm: ArmParams, *, name: str = "flexarm", timestep: float | None = None) -> str:
    """Render the MJCF (MuJoCo XML) of ``arm``: the chain of ``arm_to_urdf``, for MuJoCo.

    Parameters
    ----------
    arm : ArmParams
        The arm; every link may differ.
    name : str
        The ``<mujoco model>`` name.
    timestep : float, optional
        MuJoCo's step, s, written to ``<option timestep>``; None leaves MuJoCo's default
        (2 ms), too long for a chain of many rods (docs/mjcf.md gives measured steps).

    Returns
    -------
    str
        MJCF text loadable by ``mujoco.MjModel.from_xml_string``.  Joint names are the
        URDF's (``link{i}_motor``, ``link{i}_joint{k}``, clamps), in the same order, so that
        MuJoCo's ``qpos`` is flexarm's ``q``; joints carry ``stiffness`` (N m/rad),
        ``damping`` (N m s) and ``springref="0"``; sites ``link{i}_end`` mark the link ends;
        actuators ``link{i}_motor`` apply the motor torques (N m).
    """
    if not isinstance(name, str) or not name:
        raise ConfigError(f"arm_to_mjcf.name must be a non-empty string, got {name!r}")
    if timestep is not None:
        try:
            check_real("arm_to_mjcf", "timestep", timestep, positive=True)
        except ValueError as e:
            raise ConfigError(str(e)) from e
    chain = arm_chain(arm)
    root = ET.Element("mujoco", model=name)
    root.append(ET.Comment(f" Generated by flexarm_pin {__version__}: {chain.description} "))
    bound = _num(INERTIA_BOUND)
    ET.SubElement(root, "compiler", angle="radian", inertiafromgeom="false", boundmass=bound, boundinertia=bound)
    gravity = HORIZONTAL_GRAVITY if chain.gravity is None else (*chain.gravity, 0.0)
    option = ET.SubElement(root, "option", gravity=_nums(*gravity), integrator=INTEGRATOR)
    if timestep is not None:
        option.set("timestep", _num(timestep))
    default = ET.SubElement(root, "default")
    ET.SubElement(default, "joint", type="hinge", axis="0 0 1", limited="false", armature="0", frictionloss="0")
    ET.SubElement(default, "geom", contype="0", conaffinity="0", group="1")
    asset = ET.SubElement(root, "asset")
    for material, rgba in MATERIALS.items():
        ET.SubElement(asset, "material", name=material, rgba=rgba)
    bodies = {BASE: ET.SubElement(root, "worldbody")}
    motors = []
    for element in chain.elements:
        if isinstance(element, Joint):
            child = ET.SubElement(bodies[element.parent], "body", name=element.child, pos=_nums(element.x, 0.0, 0.0))
            stiffness = 0.0 if element.stiffness is None else element.stiffness
            ET.SubElement(
                child, "joint", name=element.name, stiffness=_num(stiffness), springref="0", damping=_num(element.damping)
            )
            bodies[element.child] = child
            if element.stiffness is None:
                motors.append(element.name)
        elif isinstance(element, Body):
            _fill_body(bodies[element.name], element)
        elif isinstance(element, EndFrame):
            ET.SubElement(bodies[element.parent], "site", name=element.name, pos=_nums(element.x, 0.0, 0.0), size="0.005")
    actuator = ET.SubElement(root, "actuator")
    for motor in motors:
        ET.SubElement(actuator, "motor", name=motor, joint=motor, gear="1")
    ET.indent(root)
    return '<?xml version="1.0"?>\n' + ET.tostring(root, encoding="unicode") + "\n"
