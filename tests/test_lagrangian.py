"""The Pinocchio arm against the hand-derived Lagrangian of the paper (eqs. 3-13).

``analytical.lumped_chain`` writes the model out in absolute rod angles Phi with numpy
alone, from the raw parameter values; here its accelerations (mapped to the URDF's
relative joint coordinates, Phi = cumsum(q)), kinetic energy and mass matrix must equal
what ``flexarm_pin`` gets from the generated URDF through Pinocchio (ABA, CRBA), to
1e-9 relative.  A second group shows that the comparison is sensitive: changing any
single lumped mass, hub or payload term of the reference makes it fail.

"Relative" is norm-wise: max |a - b| <= rtol * max |b| over the vector or matrix, since
single components can pass through zero.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from analytical import absolute_from_relative, cumsum_jacobian, lumped_chain, relative_from_absolute

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics, kinetic_energy
from flexarm_pin.model.params import ArmParams, PayloadParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.model.urdf import arm_to_urdf

RTOL = 1e-9
N_STATES = 5


def rel_err(actual, desired) -> float:
    actual, desired = np.asarray(actual), np.asarray(desired)
    return float(np.max(np.abs(actual - desired)) / np.max(np.abs(desired)))


def full_crba(model, data, q) -> np.ndarray:
    M = pin.crba(model, data, q).copy()
    return np.triu(M) + np.triu(M, 1).T


def random_states(arm: ArmModel, seed: int, count: int = N_STATES):
    """(q, v, u) with moderately large angles: motors anywhere, pseudo-joints up to ~1 rad."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.normal(0.0, 0.4, arm.nv)
        q[arm.motor_v] = rng.uniform(-np.pi, np.pi, arm.n_motors)
        v = rng.normal(0.0, 2.0, arm.nv)
        u = rng.normal(0.0, 3.0, arm.n_motors)
        yield q, v, u


def analytical_a(chain, q, v, u) -> np.ndarray:
    """Joint accelerations of the hand-derived model in relative coordinates."""
    ddPhi = chain.accelerations(absolute_from_relative(q), absolute_from_relative(v), u)
    return relative_from_absolute(ddPhi)


def pinocchio_a(arm: ArmModel, q, v, u) -> np.ndarray:
    return forward_dynamics(arm, q, v, u, np.zeros(arm.n_motors), Disturbances())


def acceleration_mismatch(chain, arm: ArmModel, seed: int) -> float:
    """Largest relative acceleration error over a few seeded states."""
    return max(rel_err(analytical_a(chain, q, v, u), pinocchio_a(arm, q, v, u)) for q, v, u in random_states(arm, seed))


def mass_matrix_mismatch(chain, arm: ArmModel, seed: int) -> float:
    T = cumsum_jacobian(arm.nv)
    data = arm.model.createData()
    errs = []
    for q, _, _ in random_states(arm, seed):
        M_q = T.T @ chain.mass_matrix(absolute_from_relative(q)) @ T
        errs.append(rel_err(M_q, full_crba(arm.model, data, q)))
    return max(errs)


ARMS = ["paper_1", "paper_2", "paper_5", "paper_13", "three_link_arm", "mixed_arm", "no_payload"]


@pytest.fixture(params=ARMS)
def arm_params(request, paper_arm_factory, three_link_arm) -> ArmParams:
    name = request.param
    if name.startswith("paper_"):
        return paper_arm_factory(int(name.split("_")[1]))
    if name == "no_payload":
        return dataclasses.replace(three_link_arm, payload=PayloadParams(mass=0.0, inertia=0.0))
    return request.getfixturevalue(name)


# --------------------------------------------------------------------------------------
# The reference is self-consistent (no Pinocchio involved)
# --------------------------------------------------------------------------------------


def test_reference_terms_are_the_derivatives_of_its_energies(three_link_arm):
    """M, the velocity products, the elastic and dissipative forces of the reference are
    the derivatives (central differences) of its kinetic energy (computed from the node
    velocities of eq. 4, not from M), Psi and R."""
    chain = lumped_chain(three_link_arm)
    rng = np.random.default_rng(11)
    n, h = chain.n, 1e-6
    Phi, dPhi = rng.normal(0, 1.0, n), rng.normal(0, 2.0, n)
    eye = np.eye(n)
    M = chain.mass_matrix(Phi)
    np.testing.assert_allclose(0.5 * dPhi @ M @ dPhi, chain.kinetic_energy(Phi, dPhi), rtol=1e-13)

    def grad(f, x):
        return np.array([(f(x + h * e) - f(x - h * e)) / (2 * h) for e in eye])

    # Lagrange: velocity terms = (dM/dt) dPhi - dK/dPhi
    dM_dt = sum(
        (chain.mass_matrix(Phi + h * e) - chain.mass_matrix(Phi - h * e)) / (2 * h) * w for e, w in zip(eye, dPhi, strict=True)
    )
    dK_dPhi = grad(lambda P: chain.kinetic_energy(P, dPhi), Phi)
    np.testing.assert_allclose(chain.velocity_terms(Phi, dPhi), dM_dt @ dPhi - dK_dPhi, atol=1e-7 * np.abs(dK_dPhi).max())
    np.testing.assert_allclose(chain.elastic_force(Phi), -grad(chain.elastic_energy, Phi), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(chain.dissipative_force(dPhi), -grad(chain.rayleigh, dPhi), rtol=1e-6, atol=1e-8)


def test_reference_generalized_forces_are_eq_13_and_act_on_one_joint(three_link_arm):
    chain = lumped_chain(three_link_arm)
    tau = np.array([1.5, -0.7, 0.3])
    Q = chain.generalized_force(tau)
    n1, n2 = 7, 5
    expected = np.zeros(chain.n)
    expected[[0, n1, n1 + n2]] = tau
    expected[[n1 - 1, n1 + n2 - 1]] -= tau[1:]
    np.testing.assert_array_equal(Q, expected)
    # virtual work (eq. 12) in relative coordinates: T^T Q has tau_i on motor i alone
    rel = cumsum_jacobian(chain.n).T @ Q
    motors = [0, n1, n1 + n2]
    np.testing.assert_allclose(rel[motors], tau, atol=1e-15)
    np.testing.assert_allclose(np.delete(rel, motors), 0.0, atol=1e-15)


# --------------------------------------------------------------------------------------
# Pinocchio against the reference
# --------------------------------------------------------------------------------------


def test_aba_equals_hand_derived_lagrangian(arm_params):
    chain = lumped_chain(arm_params)
    arm = ArmModel.from_params(arm_params)
    assert arm.nv == chain.n
    assert acceleration_mismatch(chain, arm, seed=1) <= RTOL


def test_kinetic_energy_equals_pinocchio(arm_params):
    chain = lumped_chain(arm_params)
    arm = ArmModel.from_params(arm_params)
    data = arm.model.createData()
    for q, v, _ in random_states(arm, seed=2):
        expected = chain.kinetic_energy(absolute_from_relative(q), absolute_from_relative(v))
        assert abs(pin.computeKineticEnergy(arm.model, data, q, v) - expected) <= RTOL * expected
        assert abs(kinetic_energy(arm, q, v) - expected) <= RTOL * expected


def test_crba_equals_mapped_mass_matrix(arm_params):
    """M_q = T^T M_Phi T with Phi = T q."""
    chain = lumped_chain(arm_params)
    arm = ArmModel.from_params(arm_params)
    assert mass_matrix_mismatch(chain, arm, seed=3) <= RTOL


def test_motor_torque_reaches_only_through_eq_13(three_link_arm):
    """One unit torque on motor i (and nothing else, at rest, straight) gives the
    accelerations M_q^{-1} e_motor: the reference's Q of eq. 13 mapped through T^T."""
    chain = lumped_chain(three_link_arm)
    arm = ArmModel.from_params(three_link_arm)
    q = v = np.zeros(arm.nv)
    for i in range(arm.n_motors):
        u = np.zeros(arm.n_motors)
        u[i] = 1.0
        assert rel_err(pinocchio_a(arm, q, v, u), analytical_a(chain, q, v, u)) <= RTOL


# --------------------------------------------------------------------------------------
# The comparison is sensitive to every lumped term
# --------------------------------------------------------------------------------------

# (term label in analytical.lumped_chain, what it is); rods of the 3-link arm: 7, 5, 11
PERTURBED_TERMS = [
    ("link2 node 3", "interior node mass m_2/n_2"),
    ("link1 node 7", "end node mass m_1/(2 n_1), link 1 side of joint 2"),
    ("link3 node 0", "end node mass m_3/(2 n_3), link 3 side of joint 3"),
    ("link3 node 11", "tip node mass m_3/(2 n_3)"),
    ("link2 hub mass", "hub mass m_h2"),
    ("link3 hub mass", "hub mass m_h3"),
    ("link1 hub inertia", "hub inertia J_h1"),
    ("link2 hub inertia", "hub inertia J_h2"),
    ("payload mass", "payload mass m_p"),
    ("payload inertia", "payload inertia J_p"),
]


@pytest.fixture(scope="module")
def three_link_model(three_link_arm):
    return three_link_arm, ArmModel.from_params(three_link_arm)


@pytest.mark.parametrize("label, meaning", PERTURBED_TERMS, ids=[t for t, _ in PERTURBED_TERMS])
def test_comparison_fails_when_one_term_changes(three_link_model, label, meaning):
    arm, model = three_link_model
    chain = lumped_chain(arm)
    assert acceleration_mismatch(chain, model, seed=4) <= RTOL  # the unperturbed reference agrees
    value = chain.term(label)
    assert value > 0, meaning
    wrong = chain.with_term(label, value * 1.01)  # a 1 % error in that single term
    assert acceleration_mismatch(wrong, model, seed=4) > 1e-6, meaning
    assert mass_matrix_mismatch(wrong, model, seed=4) > 1e-6, meaning


def test_base_hub_mass_is_invisible(three_link_model):
    """Hub 1 sits on the fixed base axis: its mass does nothing (docs/model.md), so changing
    it leaves the comparison passing: the failures above are physics, not noise."""
    arm, model = three_link_model
    chain = lumped_chain(arm).with_term("link1 hub mass", 123.0)
    assert acceleration_mismatch(chain, model, seed=4) <= RTOL


# --------------------------------------------------------------------------------------
# The generated URDF file alone, read by Pinocchio alone
# --------------------------------------------------------------------------------------


def check_urdf_file_against_reference(path, arm: ArmParams) -> None:
    """Pinocchio alone on the file: CRBA = reference M_q; springs (parsed here with
    xml.etree) and dampers (Pinocchio's ``model.damping``) exact."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    chain = lumped_chain(arm)
    assert model.nv == chain.n == sum(l.segments for l in arm.links)
    T = cumsum_jacobian(model.nv)
    rng = np.random.default_rng(5)
    for _ in range(N_STATES):
        q = rng.normal(0.0, 0.6, model.nv)
        M_q = T.T @ chain.mass_matrix(absolute_from_relative(q)) @ T
        assert rel_err(full_crba(model, data, q), M_q) <= RTOL

    # the flexarm namespace as the file itself declares it (no package constant)
    namespaces = dict(ns for _, ns in ET.iterparse(str(path), events=("start-ns",)))
    spring_tag = f"{{{namespaces['flexarm']}}}spring"
    joints = {j.get("name"): j for j in ET.parse(path).getroot().iter("joint")}
    for i, link in enumerate(arm.links, start=1):
        motor = joints[f"link{i}_motor"]
        assert motor.find(spring_tag) is None
        assert model.damping[model.joints[model.getJointId(f"link{i}_motor")].idx_v] == 0.0
        for k in range(1, link.segments):
            name = f"link{i}_joint{k}"
            springs = joints[name].findall(spring_tag)
            assert len(springs) == 1, name
            assert float(springs[0].get("stiffness")) == link.EI / (link.length / link.segments), name
            assert model.damping[model.joints[model.getJointId(name)].idx_v] == link.damping, name
    n_springs = sum(1 for j in joints.values() if j.find(spring_tag) is not None)
    assert n_springs == sum(l.segments - 1 for l in arm.links)


def test_generated_urdf_file_read_by_pinocchio_alone(three_link_arm, tmp_path):
    path = tmp_path / "arm.urdf"
    path.write_text(arm_to_urdf(three_link_arm))
    check_urdf_file_against_reference(path, three_link_arm)


def _arm_toml(arm: ArmParams) -> str:
    keys = ("length", "segments", "mass", "EI", "damping", "hub_mass", "hub_inertia")
    out = []
    for link in arm.links:
        out.append("[[links]]")
        out += [f"{k} = {getattr(link, k)!r}" for k in keys]
    out += ["[payload]", f"mass = {arm.payload.mass!r}", f"inertia = {arm.payload.inertia!r}"]
    return "\n".join(out) + "\n"


@pytest.mark.skipif(
    importlib.util.find_spec("flexarm_pin.cli.commands.generate") is None, reason="flexarm generate not registered yet"
)
def test_flexarm_generate_cli_file_read_by_pinocchio_alone(three_link_arm, tmp_path):
    toml = tmp_path / "arm.toml"
    toml.write_text(_arm_toml(three_link_arm))
    out = tmp_path / "out.urdf"
    proc = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "generate", str(toml), "-o", str(out)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
    check_urdf_file_against_reference(out, three_link_arm)
