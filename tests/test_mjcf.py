"""The MJCF export against flexarm_pin itself: MuJoCo loads it, and its own mass matrix, stiffness
and time integration give the modes of ``flexarm modes`` and the run of ``flexarm simulate``."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
import scipy.linalg

import flexarm_pin as fa
from flexarm_pin.cli import main
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.mjcf import arm_to_mjcf

mujoco = pytest.importorskip("mujoco")

ARM_2X10 = "[[links]]\nsegments = 10\n[[links]]\nsegments = 10\n"
STEP_TORQUES = (0.5, 0.2)  # N m on the two motors from t = 0: the arm turns by about 0.09 rad in 0.5 s
STEP_DURATION = 0.5  # s
OUTPUT_DT = 1e-3  # s


@pytest.fixture
def exported(tmp_path, monkeypatch, capsys):
    """The 2 x 10 arm file, MuJoCo's model of its MJCF written by ``flexarm generate --format mjcf``,
    flexarm's model of it and the command's line on stdout."""
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory on a warning
    arm_file = tmp_path / "arm.toml"
    arm_file.write_text(ARM_2X10)
    xml = tmp_path / "arm.xml"
    assert main(["generate", str(arm_file), "--format", "mjcf", "-o", "arm.xml"]) == 0
    line = capsys.readouterr().out
    return arm_file, mujoco.MjModel.from_xml_path(str(xml)), fa.ArmModel.from_params(fa.load_arm(arm_file)), line


def full_mass_matrix(m, d) -> np.ndarray:
    M = np.zeros((m.nv, m.nv))
    try:
        mujoco.mj_fullM(m, d, M)  # MuJoCo 4
    except TypeError:
        mujoco.mj_fullM(m, M, d.qM)  # MuJoCo 3
    return M


def joint_names(m) -> list[str]:
    return [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(m.njnt)]


def test_mujoco_loads_the_exported_arm_with_the_urdfs_joints_mass_and_kinematics(exported):
    _, m, arm, line = exported
    assert line.startswith("wrote arm.xml: 2 links, 20 hinge joints, reach 1 m")
    assert (m.nq, m.nv, m.nu) == (arm.nv, arm.nv, 2)
    assert joint_names(m) == list(arm.model.names)[1:]  # qpos is flexarm's q, joint by joint
    assert np.all(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    np.testing.assert_array_equal(m.jnt_stiffness, arm.stiffness)
    np.testing.assert_array_equal(m.dof_damping, arm.damping)
    np.testing.assert_array_equal(m.qpos_spring, 0.0)
    assert m.body_mass.sum() == pytest.approx(fa.load_arm(exported[0]).total_mass, rel=1e-13)
    d = mujoco.MjData(m)
    data = arm.create_data()
    rng = np.random.default_rng(7)
    ends = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"link{i}_end") for i in (1, 2)]
    for _ in range(3):
        q = rng.uniform(-0.5, 0.5, arm.nv)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.site_xpos[ends, :2], arm.ends(q, data), rtol=0, atol=1e-14)
        M = pin.crba(arm.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(full_mass_matrix(m, d), M, rtol=0, atol=1e-12 * np.abs(M).max())


def test_locked_motor_frequencies_from_mujocos_mass_matrix_and_stiffness_match_flexarm_modes(exported, capsys):
    """Motors held by removing their rows and columns, as ``flexarm modes`` does: the 18 modes of the
    pseudo-joints, from MuJoCo's mass matrix (mj_fullM) with its joint stiffness, and from its
    inverse dynamics differentiated (mjd_inverseFD: d qfrc / d qpos is the stiffness, d qfrc / d qacc the mass)."""
    arm_file, m, _, _ = exported
    assert main(["modes", str(arm_file), "--count", "18"]) == 0
    expected = np.array(json.loads(capsys.readouterr().out)["frequencies_hz"])
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    held = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"link{i}_motor")] for i in (1, 2)]
    moving = np.setdiff1d(np.arange(m.nv), held)
    assert len(moving) == len(expected) == 18

    def frequencies(K, M):
        sub = np.ix_(moving, moving)
        return np.sqrt(scipy.linalg.eigh(K[sub], M[sub], eigvals_only=True)) / (2 * np.pi)

    from_mass_matrix = frequencies(np.diag(m.jnt_stiffness[m.dof_jntid]), full_mass_matrix(m, d))
    np.testing.assert_allclose(from_mass_matrix, expected, rtol=1e-6)
    DfDq, DfDa = np.zeros((m.nv, m.nv)), np.zeros((m.nv, m.nv))
    mujoco.mjd_inverseFD(m, d, 1e-6, False, DfDq, None, DfDa, None, None, None, None)
    from_inverse_dynamics = frequencies(DfDq.T, DfDa.T)  # MuJoCo's Jacobians are transposed
    np.testing.assert_allclose(from_inverse_dynamics, expected, rtol=1e-6)


def mujoco_step_response(m, *, integrator: str, dt: float) -> np.ndarray:
    """Link ends (K, 2, 2) every OUTPUT_DT from rest under STEP_TORQUES, by MuJoCo at step dt; fails on a MuJoCo warning."""
    m.opt.integrator = getattr(mujoco.mjtIntegrator, integrator)
    m.opt.timestep = dt
    d = mujoco.MjData(m)
    d.ctrl[:] = STEP_TORQUES
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"link{i}_end") for i in (1, 2)]
    per_sample = round(OUTPUT_DT / dt)
    assert per_sample * dt == pytest.approx(OUTPUT_DT, rel=1e-12)
    mujoco.mj_forward(m, d)
    ends = [d.site_xpos[sites, :2].copy()]
    for k in range(1, round(STEP_DURATION / dt) + 1):
        mujoco.mj_step(m, d)
        if k % per_sample == 0:
            ends.append(d.site_xpos[sites, :2].copy())
    assert not any(w.number for w in d.warning), "MuJoCo warned (unstable at this step)"
    return np.array(ends)


def test_torque_step_without_friction_matches_flexarm_simulate_with_rk4_at_converged_steps(exported, tmp_path):
    """RK4 at 0.125 ms and at half that: both within 1e-4 m of ``flexarm simulate`` at every 1 ms sample,
    and halving the step moves the ends by less than a hundredth of that (converged).  The export's
    springs are linear (-kappa q); eq. 9's -kappa sin q differs by kappa q^3 / 6, inside these bounds here."""
    _, m, _, _ = exported
    (tmp_path / "tau.csv").write_text(
        f"t,tau_1,tau_2\n0,{STEP_TORQUES[0]},{STEP_TORQUES[1]}\n{STEP_DURATION},{STEP_TORQUES[0]},{STEP_TORQUES[1]}\n"
    )
    scenario = tmp_path / "step.toml"
    arm_table = ARM_2X10.replace("[[links]]", "[[arm.links]]")
    scenario.write_text(
        f'{arm_table}[simulation]\nduration = {STEP_DURATION}\noutput_dt = {OUTPUT_DT}\n[input]\ntorque_table = "tau.csv"\n'
    )
    assert main(["simulate", str(scenario), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 0
    expected = np.load(tmp_path / "run.npz")["ends"]
    assert np.linalg.norm(expected[-1, -1] - expected[0, -1]) > 0.05  # the tip has moved by 9 cm: a real response
    coarse = mujoco_step_response(m, integrator="mjINT_RK4", dt=1.25e-4)
    fine = mujoco_step_response(m, integrator="mjINT_RK4", dt=6.25e-5)
    assert coarse.shape == fine.shape == expected.shape
    for ends in (coarse, fine):
        assert np.linalg.norm(ends - expected, axis=-1).max() < 1e-4
    assert np.linalg.norm(coarse - fine, axis=-1).max() < 1e-6


def test_a_second_order_arm_under_gravity_with_end_bodies_has_pinocchios_mass_matrix_and_gravity():
    """The clamp springs, the end clamp to a tip body with an offset payload, end bodies and gravity in
    the plane: MuJoCo's mass matrix, bias forces at rest (gravity) and springs equal flexarm's."""
    link = fa.LinkParams(segments=4, discretization="second_order")
    params = fa.ArmParams(
        links=(
            fa.LinkParams(segments=3, discretization="second_order", end_body=fa.EndBodyParams(0.4, 0.002, (0.01, -0.02))),
            link,
        ),
        payload=fa.PayloadParams(mass=0.2, inertia=0.004, offset=(0.03, 0.01)),
        gravity=(0.0, -9.81),
    )
    arm = fa.ArmModel.from_params(params)
    m = mujoco.MjModel.from_xml_string(arm_to_mjcf(params))
    assert joint_names(m) == list(arm.model.names)[1:]
    assert "link2_end_clamp" in joint_names(m)
    np.testing.assert_array_equal(m.jnt_stiffness, arm.stiffness)
    np.testing.assert_array_equal(m.dof_damping, arm.damping)
    np.testing.assert_array_equal(m.opt.gravity, [0.0, -9.81, 0.0])
    d = mujoco.MjData(m)
    data = arm.create_data()
    rng = np.random.default_rng(3)
    for _ in range(3):
        q = rng.uniform(-0.5, 0.5, arm.nv)
        d.qpos[:] = q
        mujoco.mj_forward(m, d)
        M = pin.crba(arm.model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        np.testing.assert_allclose(full_mass_matrix(m, d), M, rtol=0, atol=1e-12 * np.abs(M).max())
        g = pin.computeGeneralizedGravity(arm.model, data, q)
        np.testing.assert_allclose(d.qfrc_bias, g, rtol=0, atol=1e-12 * np.abs(g).max())
        np.testing.assert_allclose(d.qfrc_spring, -arm.stiffness * q, rtol=0, atol=1e-12)


def test_a_massless_payload_with_an_inertia_on_an_end_clamp_loads_in_both():
    """A tip body of inertia only (second order, payload mass 0): its centre of mass at its origin, not 0 / 0."""
    params = fa.ArmParams(links=(fa.LinkParams(segments=3, discretization="second_order"),), payload=fa.PayloadParams(0.0, 0.005))
    arm = fa.ArmModel.from_params(params)
    assert "link1_end_clamp" in list(arm.model.names)
    assert np.all(np.isfinite(fa.natural_modes(arm).frequencies_hz))
    m = mujoco.MjModel.from_xml_string(arm_to_mjcf(params))
    d = mujoco.MjData(m)
    q = np.random.default_rng(5).uniform(-0.5, 0.5, arm.nv)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    M = pin.crba(arm.model, arm.create_data(), q)
    M = np.triu(M) + np.triu(M, 1).T
    np.testing.assert_allclose(full_mass_matrix(m, d), M, rtol=0, atol=1e-12 * np.abs(M).max())


def test_bad_input_gives_one_line_and_no_file(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[links]]\nsegments = 0\n")
    out = tmp_path / "arm.xml"
    for argv in (
        ["generate", str(bad), "--format", "mjcf", "-o", str(out)],
        ["generate", "--format", "mjcf", "--timestep", "0", "-o", str(out)],
        ["generate", "--timestep", "1e-4", "-o", str(out)],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert len(err.splitlines()) == 1 and err.startswith("flexarm generate: error:")
        assert not out.exists()
    with pytest.raises(SystemExit) as e:
        main(["generate", "--format", "sdf", "-o", str(out)])
    assert e.value.code == 2 and "invalid choice: 'sdf'" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="arm must be an ArmParams"):
        arm_to_mjcf("arm.toml")
    with pytest.raises(ConfigError, match=r"arm_to_mjcf\.timestep must be positive"):
        arm_to_mjcf(fa.paper_arm(segments=2), timestep=-1e-3)
