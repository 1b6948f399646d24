"""An LQR designed with python-control on the model of ``flexarm linearize --equilibrium`` brings a
hanging flexible link, started 0.3 rad off, back to its equilibrium on the nonlinear arm with the
paper's motor friction: the tip within 2 mm of where the equilibrium puts it after 1 s, which the
holding torque u0 alone does not achieve."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

import flexarm_pin as fa
from flexarm_pin.design.linear import LinearModel

HANGING = -1.5707963  # rad: the motor angle of a link hanging down under gravity = [0, -9.81]
OFFSET = 0.3  # rad: the start's motor angle error
SETTLE, DURATION, TIP_BOUND = 1.0, 1.5, 2e-3  # s, s, m
ARM = """gravity = [0.0, -9.81]

[[links]]
length = 0.6
segments = 20
mass = 0.097
EI = 1.4
damping = 0.005
hub_mass = 0.5
hub_inertia = 0.002

[payload]
mass = 0.05
inertia = 0.0
offset = [0.0, 0.01]
"""


class StateFeedback:
    """u = u0 - K (x - x_eq), x = (q, v): full-state feedback about the linear model's equilibrium."""

    def __init__(self, arm: fa.ArmModel, lin: LinearModel, gain: np.ndarray):
        self.motor_v, self.nv = arm.motor_v, arm.nv
        self.q_eq, self.u0, self.gain = np.asarray(lin.q0), np.asarray(lin.u0), gain

    def __call__(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return self.u0 - self.gain @ np.concatenate([q - self.q_eq, v])

    def feedback_gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The motor rows' own angle and rate gains, for the stiff integrator's implicit step."""
        rows = np.arange(len(self.motor_v))
        return self.motor_v, self.gain[rows, self.motor_v], self.gain[rows, self.nv + self.motor_v]


def tip_errors(arm: fa.ArmModel, controller, q_eq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, |tip - equilibrium tip|) of the nonlinear arm with friction, started with the motor OFFSET off."""
    q0 = q_eq.copy()
    q0[arm.motor_v] += OFFSET
    friction = fa.Disturbances(friction=fa.FrictionParams())
    run = fa.simulate(arm, controller, duration=DURATION, disturbances=friction, q0=q0)
    assert run.status == "ok"
    return run.t, np.linalg.norm(run.tip - arm.ends(q_eq)[-1], axis=1)


def test_lqr_on_the_hanging_equilibrium_holds_the_tip_where_u0_alone_does_not(tmp_path):
    control = pytest.importorskip("control")
    (tmp_path / "arm.toml").write_text(ARM)
    args = ["linearize", "arm.toml", "--motor-angles", str(HANGING), "--equilibrium", "-o", "lin.npz"]
    done = subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""  # every rig key given: no note of defaulted values

    lin = LinearModel.load(tmp_path / "lin.npz")
    configuration = lin.configuration
    assert configuration["equilibrium"] is True and configuration["motor_angles"] == [HANGING]
    np.testing.assert_allclose(configuration["q"], lin.q0, rtol=0, atol=1e-12)
    assert isinstance(lin.to_control(), control.StateSpace)

    arm = fa.ArmModel.from_params(fa.load_arm(tmp_path / "arm.toml"))
    nv, (m,) = arm.nv, arm.motor_v
    tip_rows = [i for i, name in enumerate(lin.output_names) if name in ("tip_x", "tip_y")]
    ctip = lin.C[tip_rows]
    Q = 1e5 * ctip.T @ ctip  # 1 / m^2: the tip's displacement
    Q[m, m] += 1e3  # 1 / rad^2: the motor angle
    Q[nv:, nv:] += np.eye(nv)  # s^2 / rad^2: every joint rate
    Q = (Q + Q.T) / 2 + 1e-6 * np.eye(len(Q))
    sys_ = lin.to_control()
    gain, _, closed_poles = control.lqr(sys_.A, sys_.B, Q, np.eye(lin.B.shape[1]))  # R: 1 / (N m)^2
    assert np.max(closed_poles.real) < 0

    q_eq = np.asarray(lin.q0)
    t, lqr_error = tip_errors(arm, StateFeedback(arm, lin, np.asarray(gain)), q_eq)
    late = t > SETTLE
    assert t[-1] >= DURATION - 1e-9 and late.sum() > 400
    assert np.max(lqr_error[late]) < TIP_BOUND, np.max(lqr_error[late])

    u0 = np.asarray(lin.u0)
    _, held_error = tip_errors(arm, lambda t, q, v: u0, q_eq)
    assert np.max(held_error[late]) > TIP_BOUND, np.max(held_error[late])
