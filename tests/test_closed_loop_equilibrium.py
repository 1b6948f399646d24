"""``[initial] equilibrium = true`` under a feedback controller: the run starts at rest in the closed
loop's equilibrium (checked by Pinocchio's aba on the arm at the run's first sample)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.results import RunResult

G, LENGTH = 9.81, 0.6
KP, KD = 10.0, 0.5
ARM = f"""[arm]
gravity = [0.0, -{G}]
[[arm.links]]
length = {LENGTH}
segments = 20
mass = 0.097
EI = 1.4
[arm.payload]
mass = 0.05
inertia = 0.0

[simulation]
duration = 0.002
output_dt = 0.001
"""
CONTROLLER_FILE = """
import numpy as np

class HoldAngle:
    def __init__(self, arm, angle):
        self.motor_v, self.angle = arm.motor_v, angle

    def reference(self, t):
        return np.array([self.angle])

    def __call__(self, t, q, v):
        return {kp} * (self.angle - q[self.motor_v]) - {kd} * v[self.motor_v]

def make(arm, scenario):
    return HoldAngle(arm, {angle!r})

def push(arm, scenario):
    return lambda t, q, v: 100.0 + 1e-3 * q[arm.motor_v]
"""


def flexarm(*args, cwd):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=cwd, capture_output=True, text=True)


def start_acceleration(run: RunResult, angle: float) -> float:
    """Largest joint acceleration at the run's first sample, rad/s^2, from aba with the PD's torque at rest."""
    arm = ArmModel.from_urdf(run.urdf)  # the motor's index, the springs and the gravity the URDF declares
    model = arm.model
    data = model.createData()
    q = run.q[0]
    tau = -arm.stiffness * np.sin(q)
    tau[arm.motor_v] += KP * (angle - q[arm.motor_v])
    a = pin.aba(model, data, q, np.zeros(model.nv), tau)
    return float(np.max(np.abs(a)))


@pytest.mark.parametrize("degrees", [-90.0, -45.0])
def test_pd_table_starts_at_rest_in_the_closed_loop_equilibrium(degrees, tmp_path):
    """A [control] PD about a fixed angle: the first sample's accelerations vanish (below 1e-6 g / L), and
    the meta records the equilibrium used; about -45 degrees the link's weight turns the motor off its reference."""
    angle = np.radians(degrees)
    (tmp_path / "s.toml").write_text(
        ARM + f"[control]\nkp = {KP}\nkd = {KD}\ntheta_ref = [{float(angle)!r}]\n[initial]\nequilibrium = true\n"
    )
    done = flexarm("simulate", "s.toml", "-o", "run.npz", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    run = RunResult.load(tmp_path / "run.npz")
    acceleration = start_acceleration(run, angle)
    print(f"PD about {degrees} deg: max |a(0)| = {acceleration:.3g} rad/s^2 = {acceleration / (G / LENGTH):.3g} g/L")
    assert acceleration < 1e-6 * G / LENGTH
    record = run.meta["initial_equilibrium"]
    assert record["closed_loop"] and np.allclose(record["q"], run.q[0], rtol=0, atol=1e-12)
    assert record["equilibrium_residual"] < 1e-9
    offset = run.q[0, 0] - angle
    if degrees == -90.0:
        assert abs(offset) < 1e-9  # hanging straight down: gravity has no moment about the motor
    else:  # the motor gives way by the static moment of the link and payload over kp, at least the rigid part of it
        assert offset < -1e-3


def test_controller_file_with_a_reference_and_initial_theta(tmp_path):
    """``--controller`` exposing ``reference(t)``: the search starts there; with ``[initial] theta`` it
    starts there instead; both end at rest in the same equilibrium."""
    angle = np.radians(-45.0)
    (tmp_path / "ctrl.py").write_text(CONTROLLER_FILE.format(kp=KP, kd=KD, angle=float(angle)))
    firsts = []
    for extra in ("", "theta = [-1.2]\n"):
        (tmp_path / "s.toml").write_text(ARM + "[initial]\nequilibrium = true\n" + extra)
        done = flexarm("simulate", "s.toml", "--controller", "ctrl.py:make", "-o", "run.npz", cwd=tmp_path)
        assert done.returncode == 0, done.stderr
        run = RunResult.load(tmp_path / "run.npz")
        assert start_acceleration(run, angle) < 1e-6 * G / LENGTH
        firsts.append(run.q[0])
    assert np.allclose(firsts[0], firsts[1], rtol=0, atol=1e-8)


def test_no_closed_loop_equilibrium_says_to_give_the_start(tmp_path):
    """A controller whose torque gravity cannot balance: one line naming initial.equilibrium and [initial] theta, no file."""
    (tmp_path / "ctrl.py").write_text(CONTROLLER_FILE.format(kp=KP, kd=KD, angle=0.0))
    (tmp_path / "s.toml").write_text(ARM + "[initial]\nequilibrium = true\n")
    done = flexarm("simulate", "s.toml", "--controller", "ctrl.py:push", "-o", "run.npz", cwd=tmp_path)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert "initial.equilibrium" in done.stderr and "[initial] theta" in done.stderr
    assert not (tmp_path / "run.npz").exists()


def test_meta_is_json_of_the_equilibrium(tmp_path):
    """The record is plain JSON in the file (motor angles, q, residual)."""
    (tmp_path / "s.toml").write_text(ARM + f"[control]\nkp = {KP}\nkd = {KD}\ntheta_ref = -1.0\n[initial]\nequilibrium = true\n")
    assert flexarm("simulate", "s.toml", "-o", "run.npz", cwd=tmp_path).returncode == 0
    with np.load(tmp_path / "run.npz") as f:
        meta = json.loads(str(f["meta"]))
    assert set(meta["initial_equilibrium"]) >= {"motor_angles", "q", "equilibrium_residual", "closed_loop"}


@pytest.mark.parametrize(
    "table, message",
    [
        ({"kp": 1.0, "kd": 0.1, "theta_ref": [0.0, 1.0]}, r"control\.theta_ref must hold 1 finite angles"),
        ({"kp": 1.0, "kd": 0.1, "theta_ref": ["a"]}, r"control\.theta_ref must be numbers"),
        ({"theta_ref": [0.0]}, r"control\.theta_ref needs control\.kp and control\.kd"),
    ],
)
def test_bad_theta_ref_is_one_line_naming_the_key(table, message):
    from flexarm_pin.config.files import control_from_dict

    with pytest.raises(ValueError, match=message):
        control_from_dict(table, 1)


def test_theta_ref_beside_a_trajectory_is_refused():
    from flexarm_pin.config.scenario import scenario_controller
    from flexarm_pin.control.trajectories import linear_path
    from flexarm_pin.model.params import paper_arm

    arm = ArmModel.from_params(paper_arm(segments=3))
    control = {"kp": [1.0, 1.0], "kd": [0.1, 0.1], "theta_ref": [0.0, 0.0], "feedforward": "none"}
    with pytest.raises(ValueError, match=r"control\.theta_ref .*\[trajectory\]"):
        scenario_controller(arm, path=linear_path.for_arm(arm), control=control, duration=1.0, output_dt=0.01)
