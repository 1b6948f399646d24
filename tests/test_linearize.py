"""Linear models (flexarm_pin.design.linear, ``flexarm linearize``): A, B, C against central
finite differences of the nonlinear right-hand side and outputs, the undamped spectrum
against the natural modes, the small-step response against the nonlinear simulation,
equilibrium checks, files and the optional python-control conversion."""

from __future__ import annotations

import json
import sys
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
import scipy.io
import scipy.linalg
import scipy.signal

from flexarm_pin.cli import main
from flexarm_pin.config.files import load_arm
from flexarm_pin.design.linear import OUTPUTS, LinearModel, linearize, motor_configuration, output_map, with_motor_pd
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics, friction_state_rate
from flexarm_pin.model.modes import moving_dofs, natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.reference import simulate_reference

H = 1e-6  # rad, rad/s, N m: central-difference step


@pytest.fixture(scope="module")
def small_arm() -> ArmModel:
    link = LinkParams(segments=10)
    return ArmModel.from_params(ArmParams(links=(link, link)))


def central_difference(f, x0: np.ndarray) -> np.ndarray:
    return np.column_stack([(f(x0 + H * e) - f(x0 - H * e)) / (2 * H) for e in np.eye(len(x0))])


def rhs(arm: ArmModel, dist: Disturbances, friction: bool):
    """Nonlinear y' = f(y, u) with y = (q, v[, tau_f]), the plain forward dynamics."""
    nv, n = arm.nv, arm.n_motors

    def f(y, u):
        q, v = y[:nv], y[nv : 2 * nv]
        z = y[2 * nv :] if friction else np.zeros(n)
        parts = [v, forward_dynamics(arm, q, v, u, z, dist)]
        return np.concatenate(parts + ([friction_state_rate(arm, v, z, dist)] if friction else []))

    return f


@pytest.mark.parametrize("case", ["bare", "friction_cogging"])
def test_a_b_c_equal_finite_differences(case, small_arm, three_link_arm, mixed_arm):
    arms = {"bare": (ArmModel.from_params(three_link_arm), Disturbances()),
            "friction_cogging": (ArmModel.from_params(mixed_arm), Disturbances.paper())}  # fmt: skip
    arm, dist = arms[case]
    friction = dist.friction is not None
    q0 = motor_configuration(arm, [0.3, -0.7, 1.1])
    lin = linearize(arm, q=q0, disturbances=dist, outputs=OUTPUTS)
    y0 = np.concatenate([q0, np.zeros(arm.nv), np.zeros(arm.n_motors if friction else 0)])
    f = rhs(arm, dist, friction)
    A = central_difference(lambda y: f(y, lin.u0), y0)
    B = central_difference(lambda u: f(y0, u), lin.u0)
    assert np.abs(A - lin.A).max() <= 1e-6 * np.abs(lin.A).max()
    assert np.abs(B - lin.B).max() <= 1e-6 * np.abs(lin.B).max()
    nv = arm.nv
    C = central_difference(lambda y: output_map(arm, OUTPUTS, y[:nv], y[nv : 2 * nv])[1], y0)
    assert np.abs(C - lin.C).max() <= 1e-6 * np.abs(lin.C).max()
    assert lin.D.shape == (len(lin.output_names), 3) and not lin.D.any()
    assert len(lin.state_names) == lin.A.shape[0] and lin.state_names[0] == "q_link1_motor"
    assert lin.state_names[nv] == "v_link1_motor" and (lin.state_names[-1] == "tau_f_3") == friction


def test_outputs_against_the_chain_geometry(three_link_arm):
    """Root moments (by hand from the springs), deflections and tip against numpy on the joint origins."""
    arm = ArmModel.from_params(three_link_arm)
    q = np.random.default_rng(3).normal(scale=0.2, size=arm.nv)
    names, y, _, _ = output_map(arm, OUTPUTS, q)
    value = dict(zip(names, y, strict=True))
    points = arm.nodes(q)[:, :2]  # joint origins base to tip, then the tip
    phi = np.cumsum(q)
    starts = list(arm.motor_v)
    for i, (s, e) in enumerate(zip(starts, [*starts[1:], arm.nv], strict=True), start=1):
        kappa = three_link_arm.links[i - 1].spring_stiffness
        # the spring moments at nodes 1 and 2 extrapolated linearly to the hub (paper layout)
        hub_moment = 2.0 * kappa * np.sin(q[s + 1]) - kappa * np.sin(q[s + 2])
        assert value[f"root_moment_{i}"] == pytest.approx(hub_moment, rel=1e-12)
        d = points[e] - points[s]  # link i from its motor to its end (the next motor, or the tip)
        across = -np.sin(phi[s]) * d[0] + np.cos(phi[s]) * d[1]
        assert value[f"deflection_{i}"] == pytest.approx(across, abs=1e-12)
    assert [value["tip_x"], value["tip_y"]] == pytest.approx(points[-1], abs=1e-12)


def test_undamped_spectrum_is_plus_minus_j_omega_of_the_modes(three_link_arm):
    params = replace(three_link_arm, links=tuple(replace(link, damping=0.0) for link in three_link_arm.links))
    arm = ArmModel.from_params(params)
    lin = linearize(arm)
    lam = lin.poles()
    free = natural_modes(arm, motors="free")
    n_rigid = 2 * arm.n_motors  # a double zero per free motor
    assert np.abs(lam[:n_rigid]).max() < 1e-6 * free.omega[0]
    flexible = lam[n_rigid:]
    assert np.abs(flexible.real).max() < 1e-9 * free.omega[-1]
    upper = np.sort(flexible.imag[flexible.imag > 0])
    np.testing.assert_allclose(upper, free.omega, rtol=1e-9)
    np.testing.assert_allclose(np.sort(-flexible.imag[flexible.imag < 0]), free.omega, rtol=1e-9)
    # motors locked (flexarm modes' default): the second-order form read off A, motor rows removed
    nv = arm.nv
    M = pin.crba(arm.model, arm.create_data(), arm.neutral())
    M = np.triu(M) + np.triu(M, 1).T
    K = -M @ lin.A[nv:, :nv]
    dofs = moving_dofs(arm, motors="locked")
    omega2 = scipy.linalg.eigh(K[np.ix_(dofs, dofs)], M[np.ix_(dofs, dofs)], eigvals_only=True)
    np.testing.assert_allclose(np.sqrt(omega2), natural_modes(arm).omega, rtol=1e-9)


@pytest.mark.parametrize("torque, within", [(1e-3, 0.01)])
def test_small_torque_step_matches_the_nonlinear_run(small_arm, torque, within):
    """A 1 mN m step on motor 1: the linear deflections follow the nonlinear ones to 1 %."""
    arm = small_arm
    lin = linearize(arm, outputs=("deflections", "motor_angles"))
    t = np.linspace(0.0, 1.0, 501)
    u = np.zeros((len(t), 2))
    u[:, 0] = torque
    _, y_lin, _ = scipy.signal.lsim((lin.A, lin.B, lin.C, lin.D), u, t, interp=False)
    run = simulate_reference(
        arm, duration=1.0, output_dt=t[1], controller=lambda t, q, v: np.array([torque, 0.0]), rtol=1e-10, atol=1e-14
    )
    y_nl = np.array([output_map(arm, ("deflections", "motor_angles"), q)[1] for q in run.q])
    scale = np.abs(y_lin[:, :2]).max(axis=0)
    assert scale.min() > 0
    assert np.all(np.abs(y_nl[:, :2] - y_lin[:, :2]).max(axis=0) <= within * scale)


def test_equilibrium_is_checked(small_arm):
    q = motor_configuration(small_arm, [0.4, -0.2])
    assert linearize(small_arm, q=q).u0 == pytest.approx([0.0, 0.0], abs=1e-12)
    bent = q.copy()
    bent[3] = 0.01
    with pytest.raises(ValueError, match=r"not a static equilibrium: .* N m unbalanced at joint link1_joint3; find one"):
        linearize(small_arm, q=bent)
    with pytest.raises(ValueError, match="q must be 20 finite"):
        linearize(small_arm, q=np.zeros(3))
    with pytest.raises(ValueError, match="unknown output 'tip'"):
        linearize(small_arm, outputs=("tip",))


def test_cogging_holds_the_motors_at_an_angle(small_arm):
    """Cogging pulls the motors: the holding torques cancel it, and the equilibrium check passes."""
    dist = Disturbances(cogging=Disturbances.paper().cogging)
    theta = np.array([0.3, 0.1])
    lin = linearize(small_arm, q=motor_configuration(small_arm, theta), disturbances=dist)
    from flexarm_pin.model.torques import cogging_torque

    assert lin.u0 == pytest.approx(-cogging_torque(dist.cogging, theta), rel=1e-12)


def test_save_and_load_npz_and_mat(small_arm, tmp_path):
    lin = linearize(small_arm, outputs=("motor_angles", "root_moments"))
    lin.save(tmp_path / "lin.npz")
    back = LinearModel.load(tmp_path / "lin.npz")
    np.testing.assert_array_equal(back.A, lin.A)
    assert back.output_names == ("theta_1", "theta_2", "root_moment_1", "root_moment_2")
    assert back.provenance["outputs"] == ["motor_angles", "root_moments"]
    lin.save(tmp_path / "lin.mat")
    mat = scipy.io.loadmat(tmp_path / "lin.mat")
    np.testing.assert_array_equal(mat["C"], lin.C)
    assert [str(x[0]) for x in mat["state_names"].ravel()][:2] == ["q_link1_motor", "q_link1_joint1"]
    with pytest.raises(ValueError, match=r"must end in \.npz or \.mat"):
        lin.save(tmp_path / "lin.csv")


def test_to_control_keeps_the_names(small_arm):
    control = pytest.importorskip("control")
    sys_ = linearize(small_arm).to_control()
    assert isinstance(sys_, control.StateSpace)
    assert sys_.output_labels == ["theta_1", "theta_2", "tip_x", "tip_y"]
    assert sys_.input_labels == ["tau_1", "tau_2"]


def test_without_python_control_the_error_names_the_extra(small_arm, monkeypatch):
    monkeypatch.setitem(sys.modules, "control", None)  # import control -> ImportError
    lin = linearize(small_arm)
    with pytest.raises(ImportError, match=r"pip install 'flexarm-pin\[control\]'"):
        lin.to_control()


def test_cli_writes_the_keys(tmp_path, capsys):
    arm = tmp_path / "arm.toml"
    arm.write_text("[[links]]\nsegments = 4\n[[links]]\nsegments = 3\n")
    out = tmp_path / "lin.npz"
    assert (
        main(["linearize", str(arm), "-o", str(out), "--outputs", "tip_position,deflections", "--motor-angles", "0.2,0.4"]) == 0
    )
    with np.load(out) as f:
        assert {"A", "B", "C", "D", "state_names", "input_names", "output_names", "provenance"} <= set(f.files)
        assert f["A"].shape == (14, 14) and list(f["output_names"]) == ["tip_x", "tip_y", "deflection_1", "deflection_2"]
        assert f["q0"][[0, 4]] == pytest.approx([0.2, 0.4])
        assert json.loads(str(f["provenance"]))["made_by"].startswith("flexarm_pin")


def test_cli_scenario_with_disturbances(tmp_path):
    scenario = tmp_path / "s.toml"
    scenario.write_text("[arm]\n[[arm.links]]\nsegments = 3\n[disturbances]\nfriction = true\ncogging = true\n")
    out = tmp_path / "lin.mat"
    assert main(["linearize", str(scenario), "-o", str(out), "--disturbances"]) == 0
    assert scipy.io.loadmat(out)["A"].shape == (7, 7)  # 3 angles, 3 rates, 1 friction state
    assert main(["linearize", str(scenario), "-o", str(tmp_path / "plain.npz")]) == 0
    with np.load(tmp_path / "plain.npz") as f:
        assert f["A"].shape == (6, 6)


def test_cli_reads_an_arm_file_with_gravity_as_modes_does(tmp_path):
    """A vertical rig (one link on a motor, gravity along -y) hanging straight down, from its arm file: the
    command's A is the Python API's on ``load_arm`` of the same file, and the file's gravity is in it (without
    it the free motor has a zero pole; a rigid link swings at the compound pendulum's frequency)."""
    down = -np.pi / 2
    links = {"flexible": "[[links]]\nsegments = 6\n", "rigid": "[[links]]\nrigid = true\nlength = 0.4\nmass = 0.3\n"}
    A = {}
    for name, link in links.items():
        for g in ("gravity = [0.0, -9.81]\n", ""):
            path = tmp_path / f"{name}{'_g' if g else ''}.toml"
            path.write_text(g + link)
            out = path.with_suffix(".npz")
            assert main(["linearize", str(path), "-o", str(out), "--motor-angles", repr(down)]) == 0
            with np.load(out) as f:
                A[path.stem] = f["A"]
    arm = ArmModel.from_params(load_arm(tmp_path / "flexible_g.toml"))
    np.testing.assert_array_equal(A["flexible_g"], linearize(arm, q=motor_configuration(arm, [down])).A)
    assert np.abs(A["flexible_g"] - A["flexible"]).max() > 1.0
    assert np.abs(np.linalg.eigvals(A["flexible"])).min() < 1e-9 < 1.0 < np.abs(np.linalg.eigvals(A["flexible_g"])).min()
    rig = load_arm(tmp_path / "rigid_g.toml")
    link, payload = rig.links[0], rig.payload
    J = link.hub_inertia + link.mass * link.length**2 / 3 + payload.mass * link.length**2 + payload.inertia
    omega = np.sqrt(9.81 * (link.mass / 2 + payload.mass) * link.length / J)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A["rigid_g"]).imag), [-omega, omega], rtol=1e-12)
    np.testing.assert_allclose(np.linalg.eigvals(A["rigid"]), [0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["-o", "X/lin.txt"], "must end in .npz or .mat"),
        (["-o", "X/lin.npz", "--outputs", "motor_angles,speed"], "unknown output 'speed'"),
        (["-o", "X/lin.npz", "--motor-angles", "0.1,x"], "--motor-angles must be comma-separated numbers"),
        (["X/missing.toml", "-o", "X/lin.npz"], "file not found"),
    ],
)
def test_cli_bad_input_is_one_line_and_no_file(argv, message, tmp_path, capsys):
    argv = [a.replace("X", str(tmp_path)) for a in argv]
    assert main(["linearize", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("segments", [10, 25])
def test_undamped_spectrum_of_the_paper_arm(segments):
    """The paper's two links at 10 and 25 rods: A's spectrum is the free modes' to 1e-9.

    The round-off of A = M^-1 (...) grows with cond(M) (6e5 at 10 rods, 2e7 at 25, 6e9 at 99):
    at 99 rods per link the lowest eigenvalue is off by 2e-6 relative (docs/linear_design.md).
    """
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=segments, damping=0.0),) * 2))
    lam = linearize(arm).poles()
    upper = np.sort(lam.imag[lam.imag > 1e-6])
    np.testing.assert_allclose(upper, natural_modes(arm, motors="free").omega, rtol=1e-9)


def test_pd_closed_loop_of_a_rigid_link_is_the_hand_quadratic():
    """One rod on a hub: J s^2 + K_D s + K_P = 0 with J from the lumped masses (eqs. 6-8)."""
    link = LinkParams(segments=1, length=0.4, mass=0.3, hub_inertia=0.02)
    params = ArmParams(links=(link,), payload=PayloadParams(mass=0.1, inertia=0.005))
    arm = ArmModel.from_params(params)
    J = link.hub_inertia + 0.5 * link.mass * link.length**2 + 0.1 * link.length**2 + 0.005  # node masses m/2 at the tip
    kp, kd = 3.0, 0.05
    lin = with_motor_pd(linearize(arm), arm, kp=[kp], kd=[kd])
    expected = np.roots([J, kd, kp])
    np.testing.assert_allclose(np.sort_complex(lin.poles()), np.sort_complex(expected), rtol=1e-10)
    f, zeta = lin.oscillatory_modes()
    assert f[0] == pytest.approx(np.sqrt(kp / J) / (2 * np.pi), rel=1e-10)
    assert zeta[0] == pytest.approx(kd / (2 * np.sqrt(kp * J)), rel=1e-10)


def test_gravity_in_the_model_is_linearized_and_its_equilibria_checked(small_arm):
    """In-plane gravity (-y) set on the Pinocchio model: hanging straight down is an equilibrium
    (held by no torque), and A, B equal finite differences there; straight along +x is not one."""
    model = pin.Model(small_arm.model)
    model.gravity = pin.Motion(np.array([0.0, -9.81, 0.0, 0.0, 0.0, 0.0]))
    arm = replace(small_arm, model=model)
    hanging = motor_configuration(arm, [-np.pi / 2, 0.0])
    lin = linearize(arm, q=hanging, outputs=("tip_position",))
    assert lin.u0 == pytest.approx([0.0, 0.0], abs=1e-9)
    f = rhs(arm, Disturbances(), friction=False)
    y0 = np.concatenate([hanging, np.zeros(arm.nv)])
    A = central_difference(lambda y: f(y, lin.u0), y0)
    assert np.abs(A - lin.A).max() <= 1e-6 * np.abs(lin.A).max()
    # hanging, gravity adds a positive semi-definite stiffness (the chain's tension): by Rayleigh every
    # frequency rises, and the two rigid modes (0 Hz weightless) become pendulum modes
    undamped = replace(arm, damping=np.zeros(arm.nv))
    weightless = replace(undamped, model=small_arm.model)
    f_g = np.abs(np.linalg.eigvals(linearize(undamped, q=hanging).A).imag)
    f_0 = np.abs(np.linalg.eigvals(linearize(weightless, q=hanging).A).imag)
    f_g, f_0 = np.sort(f_g)[::2], np.sort(f_0)[::2]  # one per conjugate pair (the rigid zeros pair too)
    assert f_0[:2] == pytest.approx([0.0, 0.0], abs=1e-6) and f_g[0] > 1.0
    assert np.all(f_g >= f_0 * (1 - 1e-9))
    with pytest.raises(ValueError, match="not a static equilibrium"):
        linearize(arm)
    # held horizontally by the motors alone is not an equilibrium either: the links sag
    with pytest.raises(ValueError, match="unbalanced at joint link1_joint1"):
        linearize(arm, q=motor_configuration(arm, [0.0, 0.0]))
