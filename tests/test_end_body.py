"""A link's ``end_body``: a rigid body bolted to its last rod (a motor housing, a clamp, a sensor block).

References here share no code with the package (numpy only, the parameters' raw numbers):

* a rigid two-link arm with an end body on link 1 against its two-body Lagrangian, derived by
  hand below (mass matrix, Coriolis and gravity terms, forward dynamics);
* a flexible link 1 carrying a heavy housing, against a linearized Hencky chain written out
  here in absolute rod angles, with the housing's mass and inertia on link 1's last rod;
  and the same housing's inertia put on the next link's ``hub_inertia`` (the rotor) instead;
* arm files without an end body render the URDF of the package before end bodies existed,
  byte for byte (that package taken from git history and run in a subprocess).
"""

from __future__ import annotations

import json
import re
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from former_code import former_urdf, unpack_commit

from flexarm_pin.cli import main
from flexarm_pin.config.files import arm_from_dict, arm_to_toml, load_arm
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes
from flexarm_pin.model.params import ArmParams, EndBodyParams, LinkParams, PayloadParams
from flexarm_pin.model.urdf import arm_to_urdf

# --------------------------------------------------------------------------------------
# A rigid two-link arm: the two-body Lagrangian by hand
# --------------------------------------------------------------------------------------


def rot(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def rot_prime(angle: float) -> np.ndarray:
    """d rot / d angle."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[-s, -c], [c, -s]])


def two_body_terms(arm: ArmParams, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """M(q), Coriolis c(q, v) and gravity g(q) of a rigid 2R arm with an end body on link 1.

    Body 1 turns by q1 about the base: a uniform rod (m1, L1), the hub rotor J_h1, the end body
    (m_e, J_e at (L1 + a, b) in body 1's frame); hub 1's mass sits on the fixed axis.  Body 2
    turns by q1 + q2 about the elbow E = L1 (cos q1, sin q1): hub 2 (m_h2 at E, rotor J_h2), a
    uniform rod (m2, L2), the payload (m_p, J_p at (L2 + p_a, p_b)).  With s2 body 2's first
    moment about E in its own frame and I2 its inertia about E,
        T = 1/2 I1 q1d^2 + 1/2 M2 |E_dot|^2 + E_dot . (w2 x R2 s2) + 1/2 I2 w2^2,
        E_dot . (w2 x R2 s2) = h(q2) q1d w2,   h = L1 (s2x cos q2 - s2y sin q2),
    so M = [[I1 + M2 L1^2 + 2 h + I2, h + I2], [h + I2, I2]], only h depends on q (via q2), and
    c = (h' (2 q1d q2d + q2d^2), -h' q1d^2) with h' = dh/dq2.  V = -g . (sum of m r).
    """
    link1, link2 = arm.links
    body, p = link1.end_body, arm.payload
    assert body is not None
    L1, L2 = link1.length, link2.length
    a, b = body.offset
    pa, pb = p.offset
    I1 = link1.hub_inertia + link1.mass * L1**2 / 3 + body.inertia + body.mass * ((L1 + a) ** 2 + b**2)
    s1 = np.array([link1.mass * L1 / 2 + body.mass * (L1 + a), body.mass * b])  # about the base, frame 1
    M2 = link2.hub_mass + link2.mass + p.mass
    s2 = np.array([link2.mass * L2 / 2 + p.mass * (L2 + pa), p.mass * pb])  # about the elbow, frame 2
    I2 = link2.hub_inertia + link2.mass * L2**2 / 3 + p.inertia + p.mass * ((L2 + pa) ** 2 + pb**2)
    q1, q2 = q
    h = L1 * (s2[0] * np.cos(q2) - s2[1] * np.sin(q2))
    dh = -L1 * (s2[0] * np.sin(q2) + s2[1] * np.cos(q2))
    M = np.array([[I1 + M2 * L1**2 + 2 * h + I2, h + I2], [h + I2, I2]])
    c = np.array([dh * (2 * v[0] * v[1] + v[1] ** 2), -dh * v[0] ** 2])
    g = np.zeros(2) if arm.gravity is None else np.array(arm.gravity)
    e1 = np.array([L1, 0.0])
    dV1 = -g @ (rot_prime(q1) @ (s1 + M2 * e1) + rot_prime(q1 + q2) @ s2)
    dV2 = -g @ (rot_prime(q1 + q2) @ s2)
    return M, c, np.array([dV1, dV2])


def rigid_arm_with_housing() -> ArmParams:
    housing = EndBodyParams(mass=0.9, inertia=0.004, offset=(0.03, -0.015))
    link1 = LinkParams(rigid=True, length=0.45, mass=0.6, hub_mass=1.2, hub_inertia=0.02, end_body=housing)
    link2 = LinkParams(rigid=True, length=0.35, mass=0.3, hub_mass=0.4, hub_inertia=0.003)
    payload = PayloadParams(mass=0.15, inertia=0.0008, offset=(0.02, 0.01))
    return ArmParams(links=(link1, link2), payload=payload, gravity=(1.3, -9.81))


def test_rigid_arm_with_an_end_body_matches_the_two_body_lagrangian():
    arm = rigid_arm_with_housing()
    model = ArmModel.from_params(arm)
    assert model.nv == 2
    data = model.create_data()
    rng = np.random.default_rng(20261223)
    for _ in range(5):
        q, v, tau = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-3, 3, 2), rng.uniform(-5, 5, 2)
        M_ref, c_ref, g_ref = two_body_terms(arm, q, v)
        M = pin.crba(model.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(M, M_ref, rtol=0, atol=1e-10)
        np.testing.assert_allclose(pin.rnea(model.model, data, q, v, np.zeros(2)), c_ref + g_ref, rtol=0, atol=1e-10)
        a_ref = np.linalg.solve(M_ref, tau - c_ref - g_ref)
        np.testing.assert_allclose(pin.aba(model.model, data, q, v, tau), a_ref, rtol=0, atol=1e-10)


def test_the_lagrangian_check_sees_the_end_body_inertia_and_offset():
    """The comparison above is sensitive to what the end body adds: without it, the mass matrix is off."""
    arm = rigid_arm_with_housing()
    bare = ArmModel.from_params(replace(arm, links=(replace(arm.links[0], end_body=None), arm.links[1])))
    q = np.array([0.4, -1.1])
    M_ref, _, _ = two_body_terms(arm, q, np.zeros(2))
    M_bare = pin.crba(bare.model, bare.create_data(), q)
    housing = arm.links[0].end_body
    assert housing is not None
    expected_gap = housing.inertia + housing.mass * ((0.45 + housing.offset[0]) ** 2 + housing.offset[1] ** 2)
    assert M_ref[0, 0] - M_bare[0, 0] == pytest.approx(expected_gap, rel=1e-12)


# --------------------------------------------------------------------------------------
# A flexible link 1 with a heavy housing: the linearized Hencky chain by hand
# --------------------------------------------------------------------------------------


def chain_frequencies(arm: ArmParams, *, elbow: str) -> np.ndarray:
    """Natural frequencies (Hz) of a paper-layout flexible link 1 (motor held) and a rigid link 2, by hand.

    Coordinates: the absolute angles Phi_1 .. Phi_n of link 1's rods and psi of link 2, small
    about the straight arm along x.  Node j (end of rod j) moves across by y_j = eta (Phi_1 + ..
    + Phi_j); link 1's nodes carry m / n (m / 2n at its ends, eq. 6).  The end body at (a, b) on
    rod n moves by (-b Phi_n', y_n' + a Phi_n') and turns with Phi_n.  Link 2 (rigid, pinned at
    node n) moves across by y_n + s psi: mass M2, first moment S2, inertia I2 about the elbow
    with its rotor J_h2 and the payload.  Springs kappa (Phi_{j+1} - Phi_j)^2 / 2.  Motor 1 held:
    Phi_1 = 0; the elbow motor ``"held"``: psi = Phi_n, or ``"free"``: psi on its own (its rigid
    mode dropped).
    """
    link1, link2 = arm.links
    assert link2.rigid and not link1.rigid and link1.discretization == "paper"
    n, eta, body, p = link1.segments, link1.length / link1.segments, link1.end_body, arm.payload
    assert body is not None
    a, b = body.offset
    nz = n + 1  # Phi_1 .. Phi_n, psi
    Y = np.zeros((n + 1, nz))  # y_j = Y[j] @ z
    for j in range(1, n + 1):
        Y[j, :j] = eta
    node = np.full(n + 1, link1.mass / n)
    node[[0, -1]] /= 2
    M = Y.T @ np.diag(node) @ Y
    tip = Y[n].copy()
    tip[n - 1] += a  # the end body's centre moves across by y_n + a Phi_n
    spin = np.zeros(nz)
    spin[n - 1] = 1.0  # Phi_n
    M += body.mass * np.outer(tip, tip) + (body.mass * b**2 + body.inertia) * np.outer(spin, spin)
    L2 = link2.length
    pa, pb = p.offset
    M2 = link2.mass + link2.hub_mass + p.mass
    S2 = link2.mass * L2 / 2 + p.mass * (L2 + pa)
    I2 = link2.mass * L2**2 / 3 + link2.hub_inertia + p.inertia + p.mass * ((L2 + pa) ** 2 + pb**2)
    psi = np.zeros(nz)
    psi[n] = 1.0
    M += M2 * np.outer(Y[n], Y[n]) + S2 * (np.outer(Y[n], psi) + np.outer(psi, Y[n])) + I2 * np.outer(psi, psi)
    K = np.zeros((nz, nz))
    kappa = link1.EI / eta
    for j in range(n - 1):
        d = np.zeros(nz)
        d[j + 1], d[j] = 1.0, -1.0
        K += kappa * np.outer(d, d)
    # z = T x: x = (Phi_2 .. Phi_n, psi) for a free elbow, (Phi_2 .. Phi_n) with psi = Phi_n for a held one
    T = np.eye(nz)[:, 1:]
    if elbow == "held":
        T = T[:, :-1].copy()
        T[n, n - 2] = 1.0
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(T.T @ M @ T, T.T @ K @ T)).real)
    if elbow == "free":
        w2 = w2[1:]  # link 2 swinging on its free bearing
    return np.sqrt(w2) / (2 * np.pi)


HOUSING = EndBodyParams(mass=1.5, inertia=0.03, offset=(0.02, 0.01))  # a heavy motor housing with gearbox
ROTOR = 0.002  # kg m^2, the elbow rotor (link 2's hub_inertia)


def flexible_arm(*, housing_inertia_on: str) -> ArmParams:
    """Link 1 a flexible strip carrying the housing; its inertia on link 1's end or on link 2's rotor."""
    if housing_inertia_on == "end_body":
        body, rotor = HOUSING, ROTOR
    else:
        body, rotor = replace(HOUSING, inertia=0.0), ROTOR + HOUSING.inertia
    link1 = LinkParams(length=0.5, segments=24, mass=0.3925, EI=6.66, hub_inertia=0.1, end_body=body)
    link2 = LinkParams(rigid=True, length=0.3, mass=0.2, hub_mass=0.3, hub_inertia=rotor)
    return ArmParams(links=(link1, link2), payload=PayloadParams(mass=0.1, inertia=0.001, offset=(0.01, 0.0)))


MOTORS = {"held": "locked", "free": "free"}


@pytest.mark.parametrize("elbow", ["held", "free"])
@pytest.mark.parametrize("placement", ["end_body", "hub_inertia"])
def test_first_coupled_frequency_matches_the_hand_chain(elbow, placement):
    arm = flexible_arm(housing_inertia_on=placement)
    expected = chain_frequencies(arm, elbow=elbow)[:3]
    modes = natural_modes(ArmModel.from_params(arm), count=3, motors=("locked", MOTORS[elbow]))
    print(f"{placement}, elbow motor {elbow}: {modes.frequencies_hz} Hz (hand chain {expected})")
    # the same lumped model: agreement to round-off; 0.5 % would be the bar against another model
    np.testing.assert_allclose(modes.frequencies_hz, expected, rtol=1e-8)


def test_housing_inertia_on_the_link_end_is_not_the_rotor():
    """The housing turns with link 1's end; the rotor with link 2.  Held elbow motor: the two are one
    rigid body, the frequencies agree.  Free elbow motor (link 2 on a torque-free bearing): they differ."""
    f = {
        (placement, elbow): natural_modes(
            ArmModel.from_params(flexible_arm(housing_inertia_on=placement)),
            count=1,
            motors=("locked", MOTORS[elbow]),
        ).frequencies_hz[0]
        for placement in ("end_body", "hub_inertia")
        for elbow in ("held", "free")
    }
    held = f["hub_inertia", "held"] / f["end_body", "held"] - 1
    free = f["hub_inertia", "free"] / f["end_body", "free"] - 1
    print(
        f"first frequency, elbow held: {f['end_body', 'held']:.6g} Hz (end body) vs {f['hub_inertia', 'held']:.6g} Hz "
        f"(rotor), {100 * held:+.3g} %; elbow free: {f['end_body', 'free']:.6g} Hz vs {f['hub_inertia', 'free']:.6g} Hz, "
        f"{100 * free:+.3g} %"
    )
    assert abs(held) < 1e-8  # round-off of two eigensolves
    assert abs(free) > 0.01  # measured: +3.7 % (and the second mode 7.58 Hz -> 27.0 Hz)


# --------------------------------------------------------------------------------------
# Arm files without an end body: the URDF of the package before end bodies, byte for byte
# --------------------------------------------------------------------------------------

BEFORE_END_BODIES = "41a0e091241fa8ab65bfb593885a9ef4b4e9c8a0"  # the last commit without end bodies

# every layout of the URDF generator: paper and second-order chains (with and without the end
# clamp), rigid links first and last, material keys, payload offsets, gravity, no payload
OLD_ARM_FILES = {
    "empty": "",
    "paper-two-links": "[[links]]\nsegments = 7\n[[links]]\nsegments = 5\nhub_mass = 0.7\n",
    "second-order-end-clamp": """
[[links]]
length = 0.6
segments = 6
discretization = "second_order"
[[links]]
segments = 4
discretization = "second_order"
[payload]
mass = 0.2
inertia = 0.003
offset = [0.02, -0.01]
""",
    "second-order-no-payload-inertia": """
[[links]]
segments = 5
discretization = "second_order"
[payload]
mass = 0.1
inertia = 0.0
""",
    "rigid-material-gravity": """
gravity = [0.0, -9.81]
[[links]]
rigid = true
length = 0.3
mass = 0.5
hub_inertia = 0.02
[[links]]
segments = 6
youngs_modulus = 7e10
second_moment = 2e-11
viscous_modulus = 1e9
[[links]]
rigid = true
length = 0.2
mass = 0.1
[payload]
mass = 0.05
offset = [0.01, 0.02]
""",
}


@pytest.fixture(scope="module")
def package_before_end_bodies(tmp_path_factory) -> Path:
    """``flexarm_pin`` and ``urdf_templates`` as they were before end bodies, unpacked from git."""
    return unpack_commit(BEFORE_END_BODIES, tmp_path_factory.mktemp("before_end_bodies"), "end bodies")


@pytest.mark.parametrize("name", sorted(OLD_ARM_FILES))
def test_old_arm_files_give_the_same_urdf_byte_for_byte(package_before_end_bodies, tmp_path, name):
    path = tmp_path / "arm.toml"
    path.write_text(OLD_ARM_FILES[name])
    old = former_urdf(package_before_end_bodies, path)
    assert old.startswith("<?xml")
    assert arm_to_urdf(load_arm(path)) == old


def test_an_end_body_changes_only_the_last_rod_of_its_link():
    """The joint and frame names stay; the end body is merged into one inertial (and adds one visual)."""
    arm = load_arm(None)
    with_body = replace(arm, links=(replace(arm.links[0], segments=4, end_body=HOUSING), replace(arm.links[1], segments=3)))
    without = replace(arm, links=(replace(arm.links[0], segments=4), replace(arm.links[1], segments=3)))
    a, b = ArmModel.from_params(with_body), ArmModel.from_params(without)
    assert list(a.model.names) == list(b.model.names)
    assert [f.name for f in a.model.frames] == [f.name for f in b.model.frames]
    changed = [a.model.names[j] for j in range(1, a.model.njoints) if not a.model.inertias[j].isApprox(b.model.inertias[j])]
    assert changed == ["link1_joint3"]  # the joint driving link 1's last rod (rod 4)
    gained = a.model.inertias[4].mass - b.model.inertias[4].mass
    assert gained == pytest.approx(HOUSING.mass, rel=1e-14)


# --------------------------------------------------------------------------------------
# Arm files: the end_body key
# --------------------------------------------------------------------------------------


def test_end_body_reads_and_writes_back():
    d = {"links": [{"segments": 3, "end_body": {"mass": 0.8, "inertia": 0.004, "offset": [0.02, -0.01]}}, {}]}
    arm = arm_from_dict(d)
    assert arm.links[0].end_body == EndBodyParams(mass=0.8, inertia=0.004, offset=(0.02, -0.01))
    assert arm.links[1].end_body is None
    assert arm.total_mass == pytest.approx(ArmParams().total_mass + 0.8, rel=1e-15)
    assert arm_from_dict(tomllib.loads(arm_to_toml(arm))) == arm
    assert arm_from_dict({"links": [{"end_body": {"mass": 1.0, "inertia": 0.0}}]}).links[0].end_body == EndBodyParams(1.0, 0.0)


@pytest.mark.parametrize(
    "end_body, message",
    [
        ({"mass": -0.1, "inertia": 0.0}, "arm.links[1].end_body.mass must be non-negative"),
        ({"mass": 0.1, "inertia": float("inf")}, "arm.links[1].end_body.inertia must be finite"),
        ({"mass": 0.1, "inertia": float("nan")}, "arm.links[1].end_body.inertia must be finite"),
        ({"mass": "heavy", "inertia": 0.0}, "arm.links[1].end_body.mass must be a number"),
        ({"mass": 0.1, "inertia": 0.0, "offset": [0.1]}, "arm.links[1].end_body.offset must be an array of two numbers"),
        ({"mass": 0.1, "inertia": 0.0, "offset": [0.1, float("nan")]}, "arm.links[1].end_body.offset must be finite"),
        ({"mass": 0.1, "inertia": 0.0, "ofset": [0, 0]}, "unknown key arm.links[1].end_body.ofset"),
        ({"inertia": 0.0}, "arm.links[1].end_body.mass is missing"),
        ({"mass": 0.1}, "arm.links[1].end_body.inertia is missing"),
        (0.5, "arm.links[1].end_body must be a table"),
    ],
)
def test_bad_end_body_is_one_line_naming_the_key(end_body, message):
    with pytest.raises(ValueError) as e:
        arm_from_dict({"links": [{"end_body": end_body}]})
    assert str(e.value).startswith(message) and "\n" not in str(e.value)


def test_flexarm_show_lists_the_end_body(capsys, tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(
        "[[links]]\nsegments = 4\nend_body = { mass = 0.8, inertia = 0.004, offset = [0.02, 0.0] }\n[[links]]\nsegments = 3\n"
    )
    assert main(["show", str(path), "--count", "1"]) == 0
    out = capsys.readouterr().out
    assert "  end body:       0.8 kg, 0.004 kg m^2 at (0.02, 0) m" in out.splitlines()
    assert "  end body:       none" in out.splitlines()
    assert main(["show", str(path), "--count", "1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["links"][0]["end_body"] == {"mass": 0.8, "inertia": 0.004, "offset": [0.02, 0.0]}
    assert d["links"][1]["end_body"] is None
    assert not any("end_body" in key for key in d["defaulted"])  # absent means none, not a paper value


# --------------------------------------------------------------------------------------
# The same arm against a continuum: an Euler-Bernoulli beam (finite elements) for link 1
# --------------------------------------------------------------------------------------


def beam_frequencies(arm: ArmParams, *, elbow: str, elements: int = 200) -> np.ndarray:
    """Natural frequencies (Hz) of link 1 as a clamped Euler-Bernoulli beam (cubic Hermite elements,
    consistent mass) carrying the end body (mass at (a, b) from its end, inertia turning with the end
    slope) and link 2 pinned at its end, as in ``chain_frequencies``."""
    link1, link2 = arm.links
    body, p = link1.end_body, arm.payload
    assert body is not None and link2.rigid
    h, mu = link1.length / elements, link1.mass / link1.length
    ke = (
        link1.EI
        / h**3
        * np.array(
            [
                [12, 6 * h, -12, 6 * h],
                [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                [-12, -6 * h, 12, -6 * h],
                [6 * h, 2 * h * h, -6 * h, 4 * h * h],
            ]
        )
    )
    me = (
        mu
        * h
        / 420
        * np.array(
            [
                [156, 22 * h, 54, -13 * h],
                [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                [54, 13 * h, 156, -22 * h],
                [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
            ]
        )
    )
    nd = 2 * (elements + 1) + 1  # (w, w') per node, then psi
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    for e in range(elements):
        idx = np.arange(2 * e, 2 * e + 4)
        K[np.ix_(idx, idx)] += ke
        M[np.ix_(idx, idx)] += me
    w, slope, psi = nd - 3, nd - 2, nd - 1
    a, b = body.offset
    tip, spin, swing, y = (np.zeros(nd) for _ in range(4))
    tip[w], tip[slope], spin[slope], swing[psi], y[w] = 1.0, a, 1.0, 1.0, 1.0
    M += body.mass * np.outer(tip, tip) + (body.mass * b**2 + body.inertia) * np.outer(spin, spin)
    L2 = link2.length
    pa, pb = p.offset
    M2 = link2.mass + link2.hub_mass + p.mass
    S2 = link2.mass * L2 / 2 + p.mass * (L2 + pa)
    I2 = link2.mass * L2**2 / 3 + link2.hub_inertia + p.inertia + p.mass * ((L2 + pa) ** 2 + pb**2)
    M += M2 * np.outer(y, y) + S2 * (np.outer(y, swing) + np.outer(swing, y)) + I2 * np.outer(swing, swing)
    T = np.eye(nd)[:, 2:]  # clamped: w = w' = 0 at the base (motor 1 held)
    if elbow == "held":
        T = T[:, :-1].copy()
        T[psi, slope - 2] = 1.0  # link 2 turns with the beam's end slope
    w2 = np.sort(np.linalg.eigvals(np.linalg.solve(T.T @ M @ T, T.T @ K @ T)).real)
    if elbow == "free":
        w2 = w2[1:]
    return np.sqrt(w2) / (2 * np.pi)


@pytest.mark.parametrize("elbow", ["held", "free"])
@pytest.mark.parametrize("placement", ["end_body", "hub_inertia"])
def test_first_coupled_frequency_matches_an_euler_bernoulli_beam(elbow, placement):
    """Link 1 as the second-order chain of 60 rods: measured within 0.03 % of the beam (the paper's
    first-order chain of 99 rods: 0.66 % to 0.75 %)."""
    arm = flexible_arm(housing_inertia_on=placement)
    arm = replace(arm, links=(replace(arm.links[0], segments=60, discretization="second_order"), arm.links[1]))
    expected = beam_frequencies(arm, elbow=elbow)[0]
    got = natural_modes(ArmModel.from_params(arm), count=1, motors=("locked", MOTORS[elbow])).frequencies_hz[0]
    print(f"{placement}, elbow {elbow}: {got:.6g} Hz, beam {expected:.6g} Hz, {100 * (got / expected - 1):+.3g} %")
    assert got == pytest.approx(expected, rel=5e-3)


# --------------------------------------------------------------------------------------
# An end body's mass and inertia as identification parameters
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def housing_rig(tmp_path_factory) -> Path:
    """A synthetic record of an arm with a 0.5 kg, 0.004 kg m^2 housing on link 1; the config starts it at
    0.3 kg, 0.002 kg m^2."""
    from identify_rigs import STRAIN_FILTER, write_rig

    from flexarm_pin.identify.sensor_model import SensorModel

    housing = EndBodyParams(mass=0.5, inertia=0.004, offset=(0.02, 0.0))
    true = ArmParams(
        links=(
            LinkParams(segments=3, length=0.4, EI=8.0, damping=0.08, end_body=housing),
            LinkParams(segments=3, EI=4.0, damping=0.08, hub_mass=0.3),
        ),
        payload=PayloadParams(mass=0.12, inertia=0.002),
    )
    start = replace(true, links=(replace(true.links[0], end_body=replace(housing, mass=0.3, inertia=0.002)), true.links[1]))
    sensors = {"root_moment_1": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
    config, _ = write_rig(
        tmp_path_factory.mktemp("housing_rig"), true, start, sensors=sensors,
        parameters={"arm.links[1].end_body.mass": (0.01, 2.0), "arm.links[1].end_body.inertia": (1e-4, 0.1)},
        duration=1.5, fit_window=(0.0, 1.0), validation_window=(1.0, 1.5),
    )  # fmt: skip
    return config


def test_identify_recovers_an_end_body_mass_and_inertia_from_a_synthetic_record(housing_rig):
    """Mass within 2 %, inertia within 5 % of the truth (measured: 0.13 % and 0.27 %; standard errors
    0.27 % and 2.4 %)."""
    from flexarm_pin.identify.config import load_identify
    from flexarm_pin.identify.fitting import fit
    from flexarm_pin.identify.problem import IdentifyProblem

    spec = load_identify(housing_rig)
    keys = ["arm.links[1].end_body.mass", "arm.links[1].end_body.inertia"]
    assert [p.key for p in spec.parameters] == keys and [p.start for p in spec.parameters] == [0.3, 0.002]
    problem = IdentifyProblem.from_spec(spec)
    result = fit(problem)
    got = dict(zip(result.keys, result.values, strict=True))
    mass, inertia = got[keys[0]], got[keys[1]]
    print(f"end body: fitted {mass:.5g} kg, {inertia:.5g} kg m^2; true 0.5 kg, 0.004 kg m^2")
    assert mass == pytest.approx(0.5, rel=0.02)
    assert inertia == pytest.approx(0.004, rel=0.05)
    fitted = problem.arm_params(result.values)  # the identified arm, as identified.toml writes it
    assert arm_from_dict(tomllib.loads(arm_to_toml(fitted))) == fitted
    assert fitted.links[0].end_body == EndBodyParams(mass=mass, inertia=inertia, offset=(0.02, 0.0))


@pytest.mark.parametrize(
    "key, message",
    [
        ("arm.links[2].end_body.mass", "link 2 of the start arm has no end_body"),
        ("arm.links[1].end_body.offset", "end_body.offset cannot be fitted"),
        ("arm.links.end_body.mass", "fitted per link"),
        ("arm.links[3].end_body.mass", "the start arm has links [1] to [2]"),
    ],
)
def test_bad_end_body_parameters_name_the_key(housing_rig, tmp_path, key, message):
    from flexarm_pin.identify.config import load_identify

    config = housing_rig.parent / f"bad_{abs(hash(key))}.toml"
    config.write_text(housing_rig.read_text().replace('key = "arm.links[1].end_body.mass"', f'key = "{key}"'))
    with pytest.raises(ValueError, match=re.escape(message)) as e:
        load_identify(config)
    assert key in str(e.value) and "\n" not in str(e.value)


def test_on_a_second_order_last_link_the_end_body_rides_the_end_clamp_body():
    """Like a payload with inertia, an end body with inertia on the last second-order link gives the end
    clamp and sits on ``link1_tip``; every arm's URDF mass is the arm's total mass."""
    link = LinkParams(segments=4, discretization="second_order", end_body=HOUSING)
    arm = ArmParams(links=(link,), payload=PayloadParams(mass=0.1, inertia=0.0))
    model = ArmModel.from_params(arm)
    names = list(model.model.names)
    assert "link1_end_clamp" in names
    tip = model.model.inertias[names.index("link1_end_clamp")]
    assert tip.mass == pytest.approx(HOUSING.mass + 0.1, rel=1e-14)
    r = np.array([HOUSING.offset, (0.0, 0.0)])  # housing and payload centres in the tip body's frame
    m = np.array([HOUSING.mass, 0.1])
    com = m @ r / m.sum()
    np.testing.assert_allclose(tip.lever[:2], com, rtol=0, atol=1e-15)
    assert tip.inertia[2, 2] == pytest.approx(HOUSING.inertia + m @ np.sum((r - com) ** 2, axis=1), rel=1e-12)
    for a in (arm, flexible_arm(housing_inertia_on="end_body"), rigid_arm_with_housing()):
        total = sum(model_i.mass for model_i in ArmModel.from_params(a).model.inertias)
        assert total == pytest.approx(a.total_mass, rel=1e-13)
