"""A lab's own rig from a scenario file: a soft link sagging under gravity starts on the elastica,
the run file's sensor signals against closed forms, and bad rig input refused in one line."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from analytical import heavy_elastica

from flexarm_pin.cli import main
from flexarm_pin.config.files import load_scenario
from flexarm_pin.config.run_inputs import initial_state
from flexarm_pin.config.scenario import run_scenario
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.sensors import kinematic_signals, root_moment
from flexarm_pin.model.statics import static_equilibrium
from flexarm_pin.simulation.integrate import simulate

L, MASS, EI, TIP_MASS, GRAVITY = 0.5, 0.3925, 0.5, 0.05, 9.81

SAGGING_RIG = f"""
[arm]
gravity = [0.0, -{GRAVITY}]
[[arm.links]]
length = {L}
segments = 99
mass = {MASS}
EI = {EI}
discretization = "second_order"
[arm.payload]
mass = {TIP_MASS}
inertia = 0.0
[simulation]
duration = 0.002
output_dt = 0.001
[input]
motor_angles = "clamp.csv"
[initial]
equilibrium = true
"""


def flexarm(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=cwd, capture_output=True, text=True)


@pytest.fixture(scope="module")
def sagging_run(tmp_path_factory):
    """The soft link clamped horizontally (its motor held at 0 by an angle table), started at equilibrium."""
    d = tmp_path_factory.mktemp("sag")
    (d / "clamp.csv").write_text("t,theta_1\n0,0\n1,0\n")
    (d / "rig.toml").write_text(SAGGING_RIG)
    return run_scenario(load_scenario(d / "rig.toml"))


@pytest.fixture(scope="module")
def elastica():
    return heavy_elastica(length=L, EI=EI, weight_per_length=MASS * GRAVITY / L, tip_weight=TIP_MASS * GRAVITY)


def test_a_sagging_soft_link_starts_on_the_heavy_elastica(sagging_run, elastica):
    tip = sagging_run.ends[0, -1]
    assert -elastica.y[-1] > 0.2 * L  # a large sag
    assert np.linalg.norm(tip - [elastica.x[-1], elastica.y[-1]]) < 1e-3 * L
    # and it is at rest there: the tip does not accelerate (1 mm/s^2 against g)
    assert np.linalg.norm(sagging_run.tip_acceleration[0]) < 1e-3


def test_root_moment_of_the_sagging_link_is_the_moment_of_its_weight(sagging_run, elastica):
    assert sagging_run.root_moment[0, 0] == pytest.approx(elastica.root_moment, rel=5e-3)


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_root_moment_under_a_tip_force_is_the_forces_moment(discretization):
    arm = ArmModel.from_params(
        ArmParams(links=(LinkParams(segments=30, EI=2.0, discretization=discretization),), payload=PayloadParams(0.0, 0.0))
    )
    force = np.array([0.8, -6.0])  # N
    eq = static_equilibrium(arm, force=force)
    x, y = eq.tip
    assert -y > 0.05  # m: a large deflection
    moment = x * force[1] - y * force[0]  # (r x F)_z about the root
    assert root_moment(arm, eq.q)[0, 0] == pytest.approx(moment, rel=5e-3)


@pytest.mark.parametrize("link", [LinkParams(segments=12, damping=0.0), LinkParams(rigid=True)], ids=["flexible", "rigid"])
def test_a_straight_link_turning_rigidly_has_no_deflection(link):
    arm = ArmModel.from_params(ArmParams(links=(link,)))
    q0, v0 = initial_state(arm, theta=[0.3], rates=[2.0])
    run = simulate(arm, duration=0.5, q0=q0, v0=v0)
    deflection, _ = kinematic_signals(arm, run.q, run.v, run.a)
    assert np.ptp(run.q[:, arm.motor_v[0]]) > 0.9  # it turns
    assert np.max(np.abs(deflection)) < 1e-12


def test_deflection_and_tip_acceleration_against_their_definitions():
    """A bent link (static, no motion): deflection from the node positions; a turning rigid
    link: tip acceleration = -omega^2 r + alpha x r."""
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=8, EI=1.0),), payload=PayloadParams(0.0, 0.0)))
    eq = static_equilibrium(arm, force=(0.0, -3.0))
    deflection, _ = kinematic_signals(arm, eq.q, np.zeros(arm.nv), np.zeros(arm.nv))
    assert deflection[0, 0] == pytest.approx(eq.tip[1], rel=1e-12)  # the hub is not turned: world y
    rigid = ArmModel.from_params(ArmParams(links=(LinkParams(rigid=True, length=0.7),), payload=PayloadParams(0.0, 0.0)))
    theta, omega, alpha = 0.4, 3.0, -2.0
    _, acc = kinematic_signals(rigid, [theta], [omega], [alpha])
    r = 0.7 * np.array([np.cos(theta), np.sin(theta)])
    np.testing.assert_allclose(acc[0], -(omega**2) * r + alpha * np.array([-r[1], r[0]]), rtol=1e-12)


def test_root_moment_is_nan_for_a_rigid_link_and_the_run_file_keeps_it(tmp_path):
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(rigid=True), LinkParams(segments=4)), gravity=(0.0, -9.81)))
    result = simulate(arm, duration=0.05)
    result.save(tmp_path / "run.npz")
    with np.load(tmp_path / "run.npz") as run:
        assert np.all(np.isnan(run["root_moment"][:, 0])) and np.all(np.isfinite(run["root_moment"][:, 1]))
        assert run["drive_torque"].shape == (51, 2) and run["deflection"].shape == (51, 2)
        assert run["tip_acceleration"].shape == (51, 2)


@pytest.fixture
def rig(tmp_path):
    (tmp_path / "angles.csv").write_text("t,theta_2\n0,0\n0.5,0.2\n1,0.3\n")
    (tmp_path / "tau.csv").write_text("t,tau_1\n0,0.1\n1,0.1\n")
    (tmp_path / "sc.toml").write_text(
        "[arm]\ngravity = [0.0, -9.81]\n[[arm.links]]\nrigid = true\n[[arm.links]]\nsegments = 4\n"
        '[simulation]\nduration = 0.2\noutput_dt = 0.01\n[input]\nmotor_angles = "angles.csv"\ntorque_table = "tau.csv"\n'
        "[initial]\ntheta = [0.1, 0.0]\n"
    )
    return tmp_path


def test_a_rig_scenario_runs_from_the_command_line(rig):
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=rig)
    assert res.returncode == 0, res.stderr
    with np.load(rig / "run.npz") as run:
        assert run["q"][0, 0] == pytest.approx(0.1)
        assert np.all(run["drive_torque"][:, 0] == 0.1)  # torque-driven from the table


@pytest.mark.parametrize(
    "file, edit, word",
    [
        ("angles.csv", lambda s: s.replace("0.5,0.2", "0.0,0.2"), "strictly increasing"),
        ("angles.csv", lambda s: "t,theta_2\n0,0\n0.1,0.2\n", "covers"),
        ("angles.csv", lambda s: s.replace("theta_2", "angle_2"), "theta_<i>"),
        ("angles.csv", lambda s: s.replace("theta_2", "theta_3"), "motor 3"),
        ("tau.csv", lambda s: s.replace("tau_1", "tau_2"), "both prescribed (input.motor_angles) and torque-driven"),
        ("sc.toml", lambda s: s.replace("rigid = true", "rigid = true\nsegments = 3"), "segments"),
        ("sc.toml", lambda s: s.replace("[0.0, -9.81]", "[0.0, nan]"), "gravity"),
        ("sc.toml", lambda s: s.replace("theta = [0.1, 0.0]", "theta = [0.1]"), "initial.theta"),
        ("sc.toml", lambda s: s.replace("theta = [0.1, 0.0]", "theta = [0.1, 0.5]"), "prescribed motion"),
        ("sc.toml", lambda s: s.replace("theta = [0.1, 0.0]", "spin = 1"), "spin"),
        ("sc.toml", lambda s: s.replace("theta = [0.1, 0.0]", 'equilibrium = "yes"'), "equilibrium"),
        ("sc.toml", lambda s: s.replace('"angles.csv"', '"nothere.csv"'), "nothere.csv"),
        # a constant torque on a free motor of a horizontal arm has no static equilibrium
        (
            "sc.toml",
            lambda s: s.replace("gravity = [0.0, -9.81]\n", "").replace("theta = [0.1, 0.0]", "equilibrium = true"),
            "initial.equilibrium",
        ),
    ],
)
def test_bad_rig_input_fails_with_one_line_and_no_output(rig, file, edit, word, capsys):
    """In process (the command's main), as the exit status and stderr of ``flexarm simulate``."""
    path = rig / file
    path.write_text(edit(path.read_text()))
    assert main(["simulate", str(rig / "sc.toml"), "-o", str(rig / "run.npz")]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and word in err, err
    assert not list(rig.glob("run.npz*")) and not list(rig.glob(".run.npz*"))
