"""URDF round trip: parameters -> URDF text -> Pinocchio model + what the URDF declares.

Total mass, link lengths, the straight-arm positions of the ``link{i}_end`` frames,
joint names, stiffness and damping read back exactly; the second-order discretization's
clamp joints; large arms generate; the text is well-formed XML with the flexarm
namespace declared, and urdfdom's ``check_urdf`` accepts it when it is installed.
"""

from __future__ import annotations

import dataclasses
import io
import os
import subprocess
import sys
import sysconfig
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.urdf import FLEXARM_NAMESPACE, arm_to_urdf

SPRING = f"{{{FLEXARM_NAMESPACE}}}spring"


def total_mass(model: pin.Model) -> float:
    return sum(model.inertias[j].mass for j in range(model.njoints))


def expected_joint_names(arm: ArmParams) -> list[str]:
    names = []
    for i, link in enumerate(arm.links, start=1):
        names.append(f"link{i}_motor")
        if link.discretization == "second_order":
            names.append(f"link{i}_clamp")
        names += [f"link{i}_joint{k}" for k in range(1, link.segments)]
        if link.discretization == "second_order" and i == arm.n_links and arm.payload.inertia > 0:
            names.append(f"link{i}_end_clamp")  # the payload turns with the beam's end section
    return names


@pytest.fixture(scope="module")
def arm_params(three_link_arm) -> ArmParams:
    return three_link_arm


@pytest.fixture(scope="module")
def arm(arm_params) -> ArmModel:
    return ArmModel.from_params(arm_params)


def test_total_mass(arm, arm_params):
    assert total_mass(arm.model) == pytest.approx(arm_params.total_mass, rel=1e-13)
    expected = sum(l.mass + l.hub_mass for l in arm_params.links) + arm_params.payload.mass
    assert arm_params.total_mass == pytest.approx(expected, rel=1e-15)


def test_joint_names_and_order(arm, arm_params):
    assert list(arm.model.names)[1:] == expected_joint_names(arm_params)
    for j in range(1, arm.model.njoints):
        assert arm.model.joints[j].shortname() == "JointModelRZ"
    # motors: the first joint of each link, base to tip
    starts = np.cumsum([0] + [l.segments for l in arm_params.links[:-1]])
    np.testing.assert_array_equal(arm.motor_v, starts)
    np.testing.assert_array_equal(arm.B[arm.motor_v], np.eye(arm.n_motors))
    assert arm.B.sum() == arm.n_motors


def test_straight_arm_link_ends_and_lengths(arm, arm_params):
    ends = arm.ends(arm.neutral())
    expected_x = np.cumsum([l.length for l in arm_params.links])
    np.testing.assert_allclose(ends[:, 0], expected_x, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ends[:, 1], 0.0, atol=1e-15)
    # the link lengths, from the frames alone
    data = arm.model.createData()
    pin.framesForwardKinematics(arm.model, data, arm.neutral())
    prev = np.zeros(3)
    for i, link in enumerate(arm_params.links, start=1):
        p = data.oMf[arm.model.getFrameId(f"link{i}_end")].translation.copy()
        assert np.linalg.norm(p - prev) == pytest.approx(link.length, rel=1e-14)
        prev = p
    assert arm.end_frames == tuple(arm.model.getFrameId(f"link{i}_end") for i in range(1, 4))


def test_link_ends_follow_a_bent_arm(arm, arm_params):
    """Every rod turned by its absolute angle: the ends are the sums of eq. 3."""
    rng = np.random.default_rng(31)
    q = rng.normal(0.0, 0.4, arm.nv)
    Phi = np.cumsum(q)
    eta = np.concatenate([np.full(l.segments, l.length / l.segments) for l in arm_params.links])
    nodes = np.stack([np.cumsum(eta * np.cos(Phi)), np.cumsum(eta * np.sin(Phi))], axis=1)
    last = np.cumsum([l.segments for l in arm_params.links]) - 1
    np.testing.assert_allclose(arm.ends(q), nodes[last], rtol=0, atol=1e-14)


def test_stiffness_and_damping_read_back_exactly(arm, arm_params):
    offset = 0
    for link in arm_params.links:
        kappa = link.EI / (link.length / link.segments)
        assert arm.stiffness[offset] == 0.0 and arm.damping[offset] == 0.0  # motor: no spring, no damper
        np.testing.assert_array_equal(arm.stiffness[offset + 1 : offset + link.segments], kappa)
        np.testing.assert_array_equal(arm.damping[offset + 1 : offset + link.segments], link.damping)
        offset += link.segments
    assert offset == arm.nv


def test_second_order_has_clamp_springs(arm_params):
    links = tuple(dataclasses.replace(l, discretization="second_order") for l in arm_params.links)
    so = ArmParams(links=links, payload=arm_params.payload)
    arm = ArmModel.from_params(so)
    assert arm.nv == sum(l.segments + 1 for l in links) + (so.payload.inertia > 0)
    assert list(arm.model.names)[1:] == expected_joint_names(so)
    if so.payload.inertia > 0:
        v = arm.model.joints[arm.model.getJointId(f"link{len(links)}_end_clamp")].idx_v
        assert arm.stiffness[v] == 2.0 * links[-1].EI / (links[-1].length / links[-1].segments)
    for i, link in enumerate(links, start=1):
        v = arm.model.joints[arm.model.getJointId(f"link{i}_clamp")].idx_v
        assert arm.stiffness[v] == 2.0 * link.EI / (link.length / link.segments)
        assert arm.damping[v] == 2.0 * link.damping
        assert arm.stiffness[v - 1] == 0.0  # the motor before it
    assert total_mass(arm.model) == pytest.approx(so.total_mass, rel=1e-13)
    np.testing.assert_allclose(arm.ends(arm.neutral())[:, 0], np.cumsum([l.length for l in links]), atol=1e-14)


def test_zero_payload_and_zero_hub(arm_params):
    links = (dataclasses.replace(arm_params.links[0], hub_mass=0.0, hub_inertia=0.0), *arm_params.links[1:])
    bare = ArmParams(links=links, payload=PayloadParams(mass=0.0, inertia=0.0))
    arm = ArmModel.from_params(bare)
    assert total_mass(arm.model) == pytest.approx(bare.total_mass, rel=1e-13)


def test_inertias_are_physically_valid(arm_params):
    """Each <inertia> is positive semi-definite and satisfies the triangle inequalities."""
    for link in ET.fromstring(arm_to_urdf(arm_params)).iter("link"):
        inertia = link.find("inertial/inertia")
        if inertia is None:
            continue
        ixx, iyy, izz = (float(inertia.get(k)) for k in ("ixx", "iyy", "izz"))
        tol = 1e-12 * max(ixx, iyy, izz, 1e-30)
        assert min(ixx, iyy, izz) >= 0.0, link.get("name")
        assert ixx + iyy >= izz - tol and iyy + izz >= ixx - tol and izz + ixx >= iyy - tol, link.get("name")


@pytest.mark.parametrize("links, segments", [(2, 99), (5, 40)])
def test_large_arms_generate(links, segments):
    arm = ArmParams(links=tuple(LinkParams(segments=segments) for _ in range(links)))
    model = ArmModel.from_params(arm)
    assert model.nv == links * segments
    assert len(model.spring_v) == links * (segments - 1)
    assert len(model.end_frames) == links
    # what the joints and bodies carry, not only how many there are
    np.testing.assert_array_equal(model.motor_v, np.arange(links) * segments)
    link = arm.links[0]
    np.testing.assert_allclose(model.stiffness[model.spring_v], link.EI / link.rod_length, rtol=1e-15)
    np.testing.assert_allclose(model.damping[model.spring_v], link.damping, rtol=1e-15)
    total = sum(link.mass + link.hub_mass for link in arm.links) + arm.payload.mass  # kg
    assert pin.computeTotalMass(model.model) == pytest.approx(total, rel=1e-13)
    np.testing.assert_allclose(model.ends(model.neutral())[:, 0], link.length * np.arange(1, links + 1), rtol=1e-14)
    assert model.reach == pytest.approx(links * link.length, rel=1e-14)


def test_urdf_is_xml_with_the_flexarm_namespace(arm_params):
    text = arm_to_urdf(arm_params)
    namespaces = [ns for _, ns in ET.iterparse(io.BytesIO(text.encode()), events=("start-ns",))]
    assert ("flexarm", FLEXARM_NAMESPACE) in namespaces
    root = ET.fromstring(text)
    assert root.tag == "robot"
    springs = [j for j in root.iter("joint") if j.find(SPRING) is not None]
    assert len(springs) == sum(l.segments - 1 for l in arm_params.links)
    # every pseudo-joint also declares its damping in the standard element
    for j in springs:
        assert float(j.find("dynamics").get("damping")) > 0
        assert j.find("axis").get("xyz") == "0 0 1"
    assert arm_to_urdf(arm_params) == text  # pure function: same text every time


def test_urdf_loads_from_a_file(arm_params, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(arm_to_urdf(arm_params))
    from_file = ArmModel.from_file(path)
    in_memory = ArmModel.from_params(arm_params)
    np.testing.assert_array_equal(from_file.stiffness, in_memory.stiffness)
    np.testing.assert_array_equal(from_file.damping, in_memory.damping)
    assert total_mass(pin.buildModelFromUrdf(str(path))) == pytest.approx(arm_params.total_mass, rel=1e-13)


def _check_urdf() -> tuple[Path, dict] | None:
    """urdfdom's check_urdf from the venv: the cmeel launcher beside the interpreter (it
    sets the library path), else the binary under the cmeel prefix with its lib/ added."""
    launcher = Path(sys.executable).parent / "check_urdf"
    if launcher.is_file() and os.access(launcher, os.X_OK):
        return launcher, dict(os.environ)
    prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
    binary = prefix / "bin" / "check_urdf"
    if binary.is_file() and os.access(binary, os.X_OK):
        env = dict(os.environ)
        env["LD_LIBRARY_PATH"] = os.pathsep.join(filter(None, [str(prefix / "lib"), env.get("LD_LIBRARY_PATH")]))
        return binary, env
    return None


@pytest.mark.skipif(_check_urdf() is None, reason="urdfdom's check_urdf is not installed")
def test_urdfdom_accepts_the_urdf(arm_params, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(arm_to_urdf(arm_params))
    exe, env = _check_urdf()
    proc = subprocess.run([str(exe), str(path)], capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Successfully Parsed XML" in proc.stdout
    assert "root Link: base" in proc.stdout
