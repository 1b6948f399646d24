"""Compliant drives: a torsional spring k and damper c between a motor's rotor and its link's hub.

References here share no code with the package (numpy and scipy only, the parameters' raw numbers):

* the two-inertia (Spong) model of a rotor J_m coupled by k, c to a rigid link J_l, derived by hand
  below: its natural frequency sqrt(k (1/J_m + 1/J_l)) (motor free) and sqrt(k / J_l) (motor
  held), its damped eigenvalues, the closed-form response to a torque step, the link's response to
  a prescribed rotor motion (scipy on the hand-written ODE) with the drive torque it takes, and the
  static deflection under gravity (tan phi = -W / k);
* the arm with a stiff drive against the same arm with the rigid drive of the paper: the
  difference falls like 1 / k;
* energy with every damper off: kinetic plus spring energy stays constant;
* MuJoCo's own mass matrix and joint stiffness of the exported MJCF: the two-inertia frequency;
* an identification round trip on a synthetic record: drive_stiffness and drive_damping recovered
  within 3 standard errors;
* arm files without a compliant drive render the URDF of the package before compliant drives
  existed, byte for byte (that package taken from git history and run in a subprocess).

The drive spring follows the law of the bending springs, torque -k sin(phi): linear to phi^2 / 6,
3e-6 at the largest twist here (4e-3 rad, a prescribed rotor; the torque step's 6e-4 rad: 6e-8),
below the tolerances.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from former_code import former_urdf, unpack_commit
from scipy.integrate import solve_ivp

from flexarm_pin.cli import main
from flexarm_pin.config.files import arm_from_dict, arm_to_dict, load_arm
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.design.linear import linearize, motor_configuration, output_map
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.statics import static_equilibrium
from flexarm_pin.model.urdf import arm_to_urdf
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.stepping import Adaptive

BEFORE_DRIVES = "76a2e730f21eb6245c21a9eb04a49c8cf298cdf2"  # the last commit without compliant drives

# The two-inertia rig: a rigid link (uniform rod, tip payload) behind a drive spring
L, M_LINK, J_M, M_HUB = 0.5, 0.4, 0.05, 1.0  # m, kg, kg m^2 (rotor), kg (on the axis: no rotary effect)
M_P, J_P = 0.1, 0.005  # kg, kg m^2: payload at the tip
K_DRIVE, C_DRIVE = 200.0, 0.05  # N m/rad, N m s/rad
J_L = M_LINK * L**2 / 3 + M_P * L**2 + J_P  # kg m^2, the link about the drive axis
W_ARM = M_LINK * L / 2 + M_P * L  # kg m: first moment of the link about the axis (times g: the gravity moment)


def spong_arm(*, k: float = K_DRIVE, c: float = C_DRIVE, gravity=None) -> ArmParams:
    link = LinkParams(rigid=True, length=L, mass=M_LINK, hub_mass=M_HUB, hub_inertia=J_M, drive_stiffness=k, drive_damping=c)
    return ArmParams(links=(link,), payload=PayloadParams(mass=M_P, inertia=J_P), gravity=gravity)


# --------------------------------------------------------------------------------------
# The two-inertia model by hand
#   J_m theta_m'' = u - k (theta_m - theta_l) - c (theta_m' - theta_l')
#   J_l theta_l'' =     k (theta_m - theta_l) + c (theta_m' - theta_l')
# --------------------------------------------------------------------------------------


def spong_free_omega(k: float, jm: float, jl: float) -> float:
    """The drive mode with the motor free: the rotor against the link, sqrt(k (1/J_m + 1/J_l))."""
    return math.sqrt(k * (1.0 / jm + 1.0 / jl))


def spong_damped_eigenvalues(k: float, c: float, jm: float, jl: float) -> np.ndarray:
    """Roots of mu s^2 + c s + k (mu = J_m J_l / (J_m + J_l)): the twist delta = theta_m - theta_l's equation."""
    mu = jm * jl / (jm + jl)
    return np.roots([mu, c, k])


def spong_step(t: np.ndarray, u: float, k: float, c: float, jm: float, jl: float) -> tuple[np.ndarray, np.ndarray]:
    """(theta_m, theta_l) from rest under a torque step u at t = 0, closed form.

    The centre of inertia theta_c = (J_m theta_m + J_l theta_l) / J turns under u alone,
    theta_c = u t^2 / (2 J); the twist delta = theta_m - theta_l obeys
    delta'' + (c / mu) delta' + (k / mu) delta = u / J_m, from rest: an underdamped step to
    delta_ss = u mu / (J_m k).  Then theta_m = theta_c + (J_l / J) delta, theta_l = theta_c - (J_m / J) delta.
    """
    j = jm + jl
    mu = jm * jl / j
    omega = math.sqrt(k / mu)
    zeta = c / (2.0 * mu * omega)
    wd = omega * math.sqrt(1.0 - zeta**2)
    delta_ss = u * mu / (jm * k)
    delta = delta_ss * (1.0 - np.exp(-zeta * omega * t) * (np.cos(wd * t) + zeta * omega / wd * np.sin(wd * t)))
    centre = u * t**2 / (2.0 * j)
    return centre + jl / j * delta, centre - jm / j * delta


def test_frequencies_match_the_two_inertia_model():
    arm = ArmModel.from_params(spong_arm())
    assert list(arm.model.names)[1:] == ["link1_motor", "link1_drive"]
    free = natural_modes(arm, motors="free").omega
    locked = natural_modes(arm, motors="locked").omega
    assert free.shape == locked.shape == (1,)
    assert free[0] == pytest.approx(spong_free_omega(K_DRIVE, J_M, J_L), rel=1e-12)
    assert locked[0] == pytest.approx(math.sqrt(K_DRIVE / J_L), rel=1e-12)


def test_linearized_eigenvalues_match_the_damped_two_inertia_model():
    """linearize's A (motors free, u held): two zero roots (the rigid turn) and mu s^2 + c s + k = 0."""
    model = linearize(ArmModel.from_params(spong_arm()), outputs=("motor_angles", "drive_deflections"))
    eig = np.linalg.eigvals(model.A)
    moving = np.sort_complex(eig[np.abs(eig) > 1e-6])
    expected = np.sort_complex(spong_damped_eigenvalues(K_DRIVE, C_DRIVE, J_M, J_L))
    assert np.sum(np.abs(eig) <= 1e-6) == 2
    np.testing.assert_allclose(moving, expected, rtol=1e-10)
    assert model.output_names == ("theta_1", "drive_deflection_1")


def test_torque_step_response_matches_the_closed_form():
    """A 0.1 N m step from rest: rotor and link angles against ``spong_step``, over 6 drive periods."""
    arm = ArmModel.from_params(spong_arm())
    u = 0.1
    duration = 0.5
    table = TorqueTable(np.array([0.0, duration]), np.array([[u], [u]]))
    run = simulate(arm, table, duration=duration, output_dt=1e-3, stepping=Adaptive(tol=1e-10, max_dt=1e-3))
    theta_m, theta_l = spong_step(run.t, u, K_DRIVE, C_DRIVE, J_M, J_L)
    twist = theta_m - theta_l
    scale = np.max(np.abs(twist))  # the drive's deflection, ~2.8e-4 rad
    assert run.q is not None
    np.testing.assert_allclose(run.q[:, 0], theta_m, rtol=0, atol=2e-3 * scale)
    np.testing.assert_allclose(run.q[:, 0] + run.q[:, 1], theta_l, rtol=0, atol=2e-3 * scale)
    np.testing.assert_allclose(-run.q[:, 1], twist, rtol=0, atol=2e-3 * scale)
    np.testing.assert_array_equal(run.drive_torque, run.u)  # the motor's torque, not the spring's
    # Radau on the plain dynamics: the same model, integrated much tighter
    ref = simulate_reference(arm, table, duration=duration, output_dt=1e-3, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(-ref.q[:, 1], twist, rtol=0, atol=3e-6 * scale)


def test_prescribed_rotor_drives_the_link_through_the_spring():
    """The rotor follows theta_m = A (1 - cos W t) exactly; the link answers through k, c (scipy on the
    hand-written ODE), and the drive torque is J_m theta_m'' + k delta + c delta'."""
    amplitude, w = 0.05, 12.0  # a twist of 4e-3 rad

    def rotor(t):
        return (
            np.array([amplitude * (1 - math.cos(w * t))]),
            np.array([amplitude * w * math.sin(w * t)]),
            np.array([amplitude * w**2 * math.cos(w * t)]),
        )

    def link_rhs(t, y):
        th, dth, _ = (x[0] for x in rotor(t))
        return [y[1], (K_DRIVE * (th - y[0]) + C_DRIVE * (dth - y[1])) / J_L]

    arm = ArmModel.from_params(spong_arm())
    duration = 0.6
    run = simulate(
        arm,
        duration=duration,
        output_dt=1e-3,
        stepping=Adaptive(tol=1e-10, max_dt=1e-3),
        prescribed=PrescribedMotion((0,), rotor),
    )
    sol = solve_ivp(link_rhs, (0.0, duration), [0.0, 0.0], t_eval=run.t, method="DOP853", rtol=1e-12, atol=1e-14)
    theta_l, dtheta_l = sol.y
    th, dth, ddth = (np.array([rotor(t)[i][0] for t in run.t]) for i in range(3))
    assert run.q is not None
    np.testing.assert_allclose(run.q[:, 0], th, rtol=0, atol=1e-9)
    twist = th - theta_l
    scale = np.max(np.abs(twist))
    np.testing.assert_allclose(run.q[:, 0] + run.q[:, 1], theta_l, rtol=0, atol=1e-3 * scale)
    torque = J_M * ddth + K_DRIVE * twist + C_DRIVE * (dth - dtheta_l)
    assert run.drive_torque is not None
    np.testing.assert_allclose(run.drive_torque[:, 0], torque, rtol=0, atol=1e-3 * np.max(np.abs(torque)))


def test_energy_is_conserved_with_every_damper_off():
    """A 2-link flexible arm, undamped, drives compliant on both motors, started with the drives
    twisted and the rotors turning: kinetic (Pinocchio's) plus spring energy (sum k (1 - cos q)) stays put."""
    link = LinkParams(segments=4, damping=0.0, drive_stiffness=400.0, drive_damping=0.0)
    arm = ArmModel.from_params(ArmParams(links=(link, replace(link, drive_stiffness=150.0))))
    q0 = arm.neutral()
    q0[arm.hub_v] = [0.01, -0.02]
    v0 = np.zeros(arm.nv)
    v0[arm.motor_v] = [0.5, -0.3]
    run = simulate(arm, duration=0.3, output_dt=2e-3, q0=q0, v0=v0, stepping=Adaptive(tol=1e-10, max_dt=5e-4))
    assert run.q is not None and run.v is not None
    data = arm.create_data()
    kinetic = np.array([pin.computeKineticEnergy(arm.model, data, q, v) for q, v in zip(run.q, run.v, strict=True)])
    stiffness = np.array(arm.stiffness)
    assert stiffness[arm.hub_v].tolist() == [400.0, 150.0]
    energy = kinetic + np.sum(stiffness * (1.0 - np.cos(run.q)), axis=1)
    drift = np.max(np.abs(energy - energy[0])) / energy[0]
    assert drift < 1e-5, drift  # 2.7e-7 measured: the adaptive steps at tol 1e-10


def test_a_stiff_drive_tends_to_the_rigid_drive():
    """Locked-motor frequencies of a flexible 2-link arm: the difference from the rigid drive
    falls like 1 / k (a tenth per decade), to 4e-5 of the frequency at k = 1e6 N m/rad."""
    base = LinkParams(segments=4)
    rigid = natural_modes(ArmModel.from_params(ArmParams(links=(base, base))), motors="locked").omega[:3]
    errors = []
    for k in (1e3, 1e4, 1e5, 1e6):
        link = replace(base, drive_stiffness=k)
        omega = natural_modes(ArmModel.from_params(ArmParams(links=(link, link))), motors="locked").omega[:3]
        errors.append(np.max(np.abs(omega - rigid) / rigid))
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 8.0) and np.all(ratios < 12.0), (errors, ratios)
    assert errors[-1] < 1e-4


def test_a_stiff_drive_run_tends_to_the_rigid_drive_run():
    """A torque pulse through stiff drives: the tip path's difference from the rigid drive's falls
    with k (at least 5 times per decade)."""
    base = LinkParams(segments=3)
    duration = 0.4
    t = np.linspace(0.0, duration, 41)
    pulse = np.where(t < 0.2, np.sin(np.pi * t / 0.2) ** 2, 0.0)
    table = TorqueTable(t, np.column_stack([2.0 * pulse, 0.5 * pulse]))
    stepping = Adaptive(tol=1e-9, max_dt=1e-3)

    def tip(link: LinkParams) -> np.ndarray:
        run = simulate(ArmModel.from_params(ArmParams(links=(link, link))), table, duration=duration, stepping=stepping)
        return run.tip

    rigid = tip(base)
    errors = [
        np.max(np.linalg.norm(tip(replace(base, drive_stiffness=k, drive_damping=0.5)) - rigid, axis=1)) for k in (1e3, 1e4, 1e5)
    ]
    assert errors[0] > errors[1] * 5 > errors[2] * 25, errors


def test_static_drive_deflection_under_gravity():
    """A horizontal rigid link held at its motor under g: tan(phi) = -g W / k, phi the drive's twist;
    the link itself (rigid) does not deflect in its hub's frame."""
    g = 9.81
    arm = ArmModel.from_params(spong_arm(gravity=(0.0, -g)))
    eq = static_equilibrium(arm, motors="locked")
    assert eq.q[0] == 0.0
    assert eq.q[1] == pytest.approx(-math.atan(g * W_ARM / K_DRIVE), rel=1e-9)
    assert arm.drive_deflection(eq.q).tolist() == [eq.q[1]]
    names, y, _, _ = output_map(arm, ("deflections", "drive_deflections"), eq.q)
    assert names == ["deflection_1", "drive_deflection_1"]
    assert abs(y[0]) < 1e-15 and y[1] == eq.q[1]


def test_hanging_link_linearized_about_its_equilibrium():
    """Hanging from the motor at -pi/2 under g: the link a pendulum of stiffness g W behind the drive
    spring.  Motor free: det(K - w^2 M) = 0 with M = diag(J_m, J_l), K = [[k, -k], [-k, k + g W]]."""
    g = 9.81
    arm = ArmModel.from_params(spong_arm(c=0.0, gravity=(0.0, -g)))
    eq = static_equilibrium(arm, motors="locked", q0=motor_configuration(arm, [-math.pi / 2]))
    assert abs(eq.q[1]) < 1e-12
    A = linearize(arm, q=eq.q).A
    omega = np.sort(np.abs(np.linalg.eigvals(A).imag))[::2]
    mass = np.diag([J_M, J_L])
    stiffness = np.array([[K_DRIVE, -K_DRIVE], [-K_DRIVE, K_DRIVE + g * W_ARM]])
    expected = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(mass, stiffness)).real))
    np.testing.assert_allclose(omega, expected, rtol=1e-9)
    locked = natural_modes(arm, motors="locked", q=eq.q).omega
    assert locked[0] == pytest.approx(math.sqrt((K_DRIVE + g * W_ARM) / J_L), rel=1e-9)


def test_a_run_records_the_drive_deflection_and_exports_it(tmp_path):
    """``drive_deflection`` of a run is the drive joint's angle (hub minus rotor), saved, exported as
    ``drive_deflection_1_rad``, read back as a record column and a study metric; an arm without a
    compliant drive has none, and its run file no such key."""
    from flexarm_pin.identify.records import load_record, signal_unit
    from flexarm_pin.report.export import csv_columns, read_arrays
    from flexarm_pin.simulation.results import RunResult
    from flexarm_pin.studies.sweep.signal_metrics import parse_metric

    arm = ArmModel.from_params(spong_arm())
    table = TorqueTable(np.array([0.0, 0.1]), np.array([[0.1], [0.1]]))
    run = simulate(arm, table, duration=0.1, output_dt=1e-3)
    assert run.q is not None and run.drive_deflection is not None
    np.testing.assert_array_equal(run.drive_deflection[:, 0], run.q[:, 1])
    run.save(tmp_path / "run.npz")
    loaded = RunResult.load(tmp_path / "run.npz")
    np.testing.assert_array_equal(loaded.drive_deflection, run.drive_deflection)
    assert parse_metric("peak(drive_deflection_1)").value(loaded) == np.max(np.abs(run.q[:, 1]))
    names, columns = csv_columns(read_arrays(tmp_path / "run.npz"))
    assert "drive_deflection_1_rad" in names and signal_unit("drive_deflection_1") == "rad"
    record = tmp_path / "record.csv"
    keep = [names.index(n) for n in ("t_s", "theta_1_rad", "drive_deflection_1_rad")]
    np.savetxt(record, columns[:, keep], delimiter=",", header="t_s,theta_1_rad,drive_deflection_1_rad", comments="")
    rec = load_record(record, n_motors=1)
    np.testing.assert_allclose(rec.signals["drive_deflection_1"], run.q[:, 1], rtol=0, atol=1e-15)
    plain = simulate(ArmModel.from_params(ArmParams(links=(LinkParams(rigid=True),))), table, duration=0.01)
    assert plain.drive_deflection is None
    plain.save(tmp_path / "plain.npz")
    with np.load(tmp_path / "plain.npz") as f:
        assert "drive_deflection" not in f.files
    with pytest.raises(ValueError, match="has no drive_deflection"):
        parse_metric("peak(drive_deflection_1)").value(plain)


def test_flexible_link_deflection_is_measured_behind_the_drive():
    """A twisted drive turns the whole link: the link end moves but the link does not bend, so its
    deflection (in the hub body's frame) is zero while the drive deflection is the twist."""
    link = LinkParams(segments=4, drive_stiffness=300.0)
    arm = ArmModel.from_params(ArmParams(links=(link, LinkParams(segments=3))))
    q = arm.neutral()
    q[arm.hub_v[0]] = 0.05
    names, y, _, _ = output_map(arm, ("deflections", "drive_deflections"), q)
    assert names == ["deflection_1", "deflection_2", "drive_deflection_1", "drive_deflection_2"]
    np.testing.assert_allclose(y[:2], 0.0, atol=1e-15)
    assert y[2:].tolist() == [0.05, 0.0]
    assert arm.hub_v.tolist() == [1, 5] and arm.motor_v.tolist() == [0, 5]


# --------------------------------------------------------------------------------------
# Arm files: the keys, and the rigid drive unchanged
# --------------------------------------------------------------------------------------


def test_drive_keys_read_and_write_back():
    arm = arm_from_dict({"links": [{"segments": 3, "drive_stiffness": 900.0, "drive_damping": 0.2}, {"drive_stiffness": 50}]})
    assert (arm.links[0].drive_stiffness, arm.links[0].drive_damping) == (900.0, 0.2)
    assert (arm.links[1].drive_stiffness, arm.links[1].drive_damping) == (50.0, 0.0)
    assert arm_from_dict(arm_to_dict(arm)) == arm
    plain = arm_to_dict(arm_from_dict({}))
    assert all("drive_stiffness" not in link and "drive_damping" not in link for link in plain["links"])


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"drive_stiffness": -1.0}, r"links\[1\]\.drive_stiffness must be positive"),
        ({"drive_stiffness": 0.0}, r"links\[1\]\.drive_stiffness must be positive"),
        ({"drive_stiffness": float("nan")}, r"links\[1\]\.drive_stiffness must be finite"),
        ({"drive_stiffness": "stiff"}, r"links\[1\]\.drive_stiffness must be a number"),
        ({"drive_damping": 0.1}, r"links\[1\]\.drive_damping needs drive_stiffness"),
        ({"drive_stiffness": 100.0, "drive_damping": -0.1}, r"links\[1\]\.drive_damping must be non-negative"),
        ({"drive_stiffness": 100.0, "drive_damping": float("inf")}, r"links\[1\]\.drive_damping must be finite"),
        ({"drive_stiffness": 100.0, "hub_inertia": 0.0}, r"links\[1\]\.drive_stiffness needs a positive hub_inertia"),
        ({"drive_stiffness": 100.0, "discretization": "second_order"}, r"links\[1\]\.drive_stiffness is not available"),
    ],
)
def test_bad_drive_keys_name_the_key(table, message):
    with pytest.raises(ValueError, match=message) as info:
        arm_from_dict({"links": [table]})
    assert "\n" not in str(info.value)


def test_bad_drive_key_exits_2_from_the_command_line(tmp_path, capsys):
    path = tmp_path / "arm.toml"
    path.write_text("[[links]]\ndrive_damping = 0.3\n")
    out = tmp_path / "arm.urdf"
    assert main(["generate", str(path), "-o", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "drive_damping needs drive_stiffness" in err and "\n" not in err
    assert not out.exists()


def test_modes_command_reads_a_compliant_drive(tmp_path, capsys):
    path = tmp_path / "arm.toml"
    path.write_text(
        f"[[links]]\nrigid = true\nlength = {L}\nmass = {M_LINK}\nhub_mass = {M_HUB}\nhub_inertia = {J_M}\n"
        f"drive_stiffness = {K_DRIVE}\n[payload]\nmass = {M_P}\ninertia = {J_P}\n"
    )
    assert main(["modes", str(path), "--count", "1"]) == 0
    import json

    hz = json.loads(capsys.readouterr().out)["frequencies_hz"]
    assert hz[0] == pytest.approx(math.sqrt(K_DRIVE / J_L) / (2 * math.pi), rel=1e-10)


OLD_ARM_FILES = {
    "paper": "",
    "three-links-end-body": """
[[links]]
segments = 5
end_body = { mass = 0.8, inertia = 0.004, offset = [0.02, -0.01] }
[[links]]
rigid = true
length = 0.3
[[links]]
segments = 4
discretization = "second_order"
[payload]
mass = 0.2
inertia = 0.001
""",
    "gravity-rigid": """
gravity = [0.0, -9.81]
[[links]]
rigid = true
mass = 0.5
hub_inertia = 0.02
[[links]]
segments = 6
damping_ratio = 0.02
""",
}


@pytest.fixture(scope="module")
def package_before_drives(tmp_path_factory) -> Path:
    """``flexarm_pin`` and ``urdf_templates`` as they were before compliant drives, unpacked from git."""
    return unpack_commit(BEFORE_DRIVES, tmp_path_factory.mktemp("before_drives"), "compliant drives")


@pytest.mark.parametrize("name", sorted(OLD_ARM_FILES))
def test_arm_files_without_drives_give_the_same_urdf_byte_for_byte(package_before_drives, tmp_path, name):
    path = tmp_path / "arm.toml"
    path.write_text(OLD_ARM_FILES[name])
    old = former_urdf(package_before_drives, path)
    assert old.startswith("<?xml")
    new = arm_to_urdf(load_arm(path))
    assert new == old
    assert "_drive" not in new and "_rotor" not in new


# --------------------------------------------------------------------------------------
# Identification: drive_stiffness and drive_damping are fitted parameters
# --------------------------------------------------------------------------------------


def test_identify_recovers_a_drive_stiffness_and_damping(tmp_path):
    """A synthetic record (the model's own, seeded noise) of a rigid link 1 behind a compliant drive
    (k = 200 N m/rad, c = 0.1: a 5 Hz drive mode against the prescribed rotor) and a flexible link 2,
    with a root strain, a tip accelerometer and the drive's twist (a link-side encoder's record column):
    the fit from k 1.5 times too stiff and c 3 times too large recovers both, and EI, within 3 standard
    errors."""
    from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

    from flexarm_pin.identify.config import load_identify
    from flexarm_pin.identify.fitting import IdentifyProblem, fit
    from flexarm_pin.identify.sensor_model import SensorModel
    from flexarm_pin.identify.statistics import statistics

    base = rigid_flexible(segments=3)
    true = replace(base, links=(replace(base.links[0], drive_stiffness=200.0, drive_damping=0.1), base.links[1]))
    start = replace(
        true,
        links=(replace(true.links[0], drive_stiffness=300.0, drive_damping=0.3), replace(true.links[1], EI=6.0)),
    )
    sensors = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel(), "drive_deflection_1": SensorModel()}
    params = {
        "arm.links[1].drive_stiffness": (20.0, 2000.0),
        "arm.links[1].drive_damping": (0.01, 1.0),
        "arm.links[2].EI": (0.5, 50.0),
    }
    # the fit's default fixed step (0.5 ms): at 1 ms its bias on EI (0.12 %) is 4 of these standard errors
    config, _ = write_rig(tmp_path, true, start, sensors=sensors, parameters=params, extra='[fit]\nprefit = "none"', dt=None)
    problem = IdentifyProblem.from_spec(load_identify(config))
    result = fit(problem)
    stats = statistics(problem, result)
    got = dict(zip(result.keys, result.values, strict=True))
    truth = {"arm.links[1].drive_stiffness": 200.0, "arm.links[1].drive_damping": 0.1, "arm.links[2].EI": 5.0}
    errors = {p["key"]: p["standard_error"] for p in stats["parameters"]}
    for key, value in truth.items():
        assert abs(got[key] - value) < 3 * errors[key], (key, got[key], errors[key])
        assert errors[key] < 0.1 * value, (key, errors[key])
    identified = load_arm(tmp_path / "arm.toml")
    assert identified.links[0].drive_stiffness == 300.0  # the start arm file is left as it was


def test_a_drive_parameter_needs_a_compliant_drive_in_the_start_arm(tmp_path):
    from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

    from flexarm_pin.identify.config import load_identify

    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path,
        true,
        true,
        sensors={"root_moment_2": STRAIN_FILTER},
        parameters={"arm.links[1].drive_stiffness": (20.0, 2000.0)},
    )
    with pytest.raises(ValueError, match=r"drive_stiffness needs a compliant drive in the start arm") as info:
        load_identify(config)
    assert "\n" not in str(info.value)


# --------------------------------------------------------------------------------------
# The commands: simulate (closed loop with friction and cogging) and linearize --equilibrium
# --------------------------------------------------------------------------------------

SCENARIO = """
[arm]
links = [{{ segments = 5{drive} }}, {{ segments = 5{drive} }}]
[simulation]
duration = 0.3
[trajectory]
kind = "linear"
[control]
feedforward = "rigid"
kp = [25.0, 22.0]
kd = [0.42, 0.22]
[disturbances]
friction = true
cogging = true
"""


def test_simulate_command_closed_loop_through_stiff_drives_stays_near_the_rigid_drive(tmp_path):
    """tau_0 + PD on the rotors, friction and cogging on them: with k = 1e5 N m/rad (c = 5 N m s/rad) the
    links' ends follow the rigid drive's run to 3e-5 m, and drive_torque is the commanded torque."""
    from flexarm_pin.simulation.results import RunResult

    runs = {}
    for name, drive in (("rigid", ""), ("compliant", ", drive_stiffness = 1e5, drive_damping = 5.0")):
        path = tmp_path / f"{name}.toml"
        path.write_text(SCENARIO.format(drive=drive))
        assert main(["simulate", str(path), "-o", str(tmp_path / f"{name}.npz")]) == 0
        runs[name] = RunResult.load(tmp_path / f"{name}.npz")
    rigid, compliant = runs["rigid"], runs["compliant"]
    assert compliant.q is not None and compliant.q.shape[1] == rigid.q.shape[1] + 2
    np.testing.assert_array_equal(compliant.drive_torque, compliant.u)
    gap = np.max(np.linalg.norm(compliant.ends - rigid.ends, axis=-1))
    assert 0 < gap < 3e-5, gap  # 7.5e-6 m measured


def test_linearize_command_about_the_hanging_equilibrium(tmp_path):
    from flexarm_pin.design.linear import LinearModel

    g = 9.81
    arm = tmp_path / "arm.toml"
    arm.write_text(
        f"gravity = [0.0, -{g}]\n[[links]]\nrigid = true\nlength = {L}\nmass = {M_LINK}\nhub_mass = {M_HUB}\n"
        f"hub_inertia = {J_M}\ndrive_stiffness = {K_DRIVE}\n[payload]\nmass = {M_P}\ninertia = {J_P}\n"
    )
    out = tmp_path / "lin.npz"
    args = ["linearize", str(arm), "-o", str(out), "--outputs", "motor_angles,drive_deflections", "--motor-angles", "-1.2"]
    assert main([*args, "--equilibrium"]) == 0
    model = LinearModel.load(out)
    assert model.output_names == ("theta_1", "drive_deflection_1")
    # the link hangs off the held rotor at -1.2 rad: k sin(phi) = -g W cos(-1.2 + phi)
    phi = model.q0[1]
    assert K_DRIVE * math.sin(phi) == pytest.approx(-g * W_ARM * math.cos(-1.2 + phi), rel=1e-9)
    assert model.u0[0] == pytest.approx(g * W_ARM * math.cos(-1.2 + phi), rel=1e-9)
    assert main(args) == 2  # the straight drive at -1.2 rad is no equilibrium: the command names the joint


def test_mjcf_export_carries_the_drive_spring_and_mujoco_finds_the_two_inertia_frequency(tmp_path, monkeypatch):
    """MuJoCo's own mass matrix and joint stiffness of the exported two-inertia rig: the drive mode at
    sqrt(k (1/J_m + 1/J_l)) (motor free); on a 2-link arm the drive joints carry k and c, and only the
    motors are actuated."""
    mujoco = pytest.importorskip("mujoco")
    import scipy.linalg

    from flexarm_pin.model.mjcf import arm_to_mjcf

    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning
    m = mujoco.MjModel.from_xml_string(arm_to_mjcf(spong_arm()))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, M)  # MuJoCo 4
    except TypeError:
        mujoco.mj_fullM(m, M, d.qM)  # MuJoCo 3
    omega2 = scipy.linalg.eigh(np.diag(m.jnt_stiffness), M, eigvals_only=True)
    assert omega2[0] == pytest.approx(0.0, abs=1e-9)
    assert math.sqrt(omega2[1]) == pytest.approx(spong_free_omega(K_DRIVE, J_M, J_L), rel=1e-12)
    link = LinkParams(segments=3, drive_stiffness=700.0, drive_damping=0.4)
    params = ArmParams(links=(link, replace(link, drive_stiffness=300.0)))
    arm = ArmModel.from_params(params)
    m = mujoco.MjModel.from_xml_string(arm_to_mjcf(params))
    names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]
    assert names == list(arm.model.names)[1:]
    assert names[1] == "link1_drive" and m.jnt_stiffness[1] == 700.0 and m.dof_damping[1] == 0.4
    np.testing.assert_array_equal(m.jnt_stiffness, arm.stiffness)
    np.testing.assert_array_equal(m.dof_damping, arm.damping)
    actuated = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in m.actuator_trnid[:, 0]]
    assert actuated == ["link1_motor", "link2_motor"]


def test_show_lists_a_compliant_drive(tmp_path, capsys):
    path = tmp_path / "arm.toml"
    path.write_text("[[links]]\nsegments = 3\ndrive_stiffness = 500.0\ndrive_damping = 0.2\n[[links]]\nsegments = 2\n")
    assert main(["show", str(path)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":", 1)[1].strip() for line in lines if line.strip().startswith("drive:")] == [
        "compliant, 500 N m/rad, 0.2 N m s/rad"
    ]
    assert main(["show", str(path), "--json"]) == 0
    import json

    links = json.loads(capsys.readouterr().out)["links"]
    assert [link["drive"] for link in links] == [{"stiffness": 500.0, "damping": 0.2}, None]
