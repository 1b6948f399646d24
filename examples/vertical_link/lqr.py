"""An LQR for the hanging link, designed with python-control on the model of ``flexarm linearize``.

    python lqr.py lin.npz                                            # design: writes lqr.npz
    flexarm simulate hold.toml --controller lqr.py:make -o hold.npz  # run it on the nonlinear arm

The design weighs the tip's displacement (from the model's ``tip_x``, ``tip_y`` outputs), the motor
angle and every joint rate; ``make`` turns the gain into full-state feedback
u = u0 - K (x - x0), x = (q, v), about the equilibrium the model was linearized at (``q0``, held by
the torque ``u0``). Needs python-control: ``pip install ".[control]"``.
"""

import argparse
from pathlib import Path

import numpy as np

import flexarm_pin as fa

GAIN_FILE = Path(__file__).with_name("lqr.npz")
TIP_WEIGHT = 1e5  # 1/m^2: the tip's displacement from the equilibrium
MOTOR_WEIGHT = 1e3  # 1/rad^2: the motor angle
RATE_WEIGHT = 1.0  # s^2/rad^2: every joint rate
TORQUE_WEIGHT = 1.0  # 1/(N m)^2: the motor torque


def design(lin: fa.LinearModel) -> tuple[np.ndarray, np.ndarray]:
    """(K, closed-loop poles) of the LQR on ``lin``; K is (N, 2 nv)."""
    import control

    nv = len(lin.q0)
    tip = [i for i, name in enumerate(lin.output_names) if name in ("tip_x", "tip_y")]
    motors = [i for i, name in enumerate(lin.state_names[:nv]) if name.endswith("_motor")]
    if len(tip) != 2:
        raise SystemExit("lqr.py: the model needs the tip_position outputs (flexarm linearize --outputs ...,tip_position)")
    weights = TIP_WEIGHT * lin.C[tip].T @ lin.C[tip]
    weights[motors, motors] += MOTOR_WEIGHT
    weights[nv:, nv:] += RATE_WEIGHT * np.eye(nv)
    weights = (weights + weights.T) / 2 + 1e-6 * np.eye(len(weights))  # symmetric, positive definite
    gain, _, poles = control.lqr(lin.A, lin.B, weights, TORQUE_WEIGHT * np.eye(lin.B.shape[1]))
    return np.asarray(gain), np.asarray(poles)


def make(arm, scenario):
    """The controller for ``flexarm simulate --controller lqr.py:make``, from the gain ``lqr.npz``."""
    with np.load(GAIN_FILE) as saved:
        gain, q0, u0 = saved["K"], saved["q0"], saved["u0"]
    if gain.shape != (arm.n_motors, 2 * arm.nv):
        needed = (arm.n_motors, 2 * arm.nv)
        raise ValueError(f"{GAIN_FILE.name} holds a gain for another arm: {gain.shape}, this arm needs {needed}")

    def controller(t, q, v):
        return u0 - gain @ np.concatenate([q - q0, v])

    return controller


def main():
    parser = argparse.ArgumentParser(description="design an LQR on a linear model of flexarm linearize")
    parser.add_argument("model", help="linear model file (.npz) of flexarm linearize")
    args = parser.parse_args()
    lin = fa.LinearModel.load(args.model)
    gain, poles = design(lin)
    np.savez(GAIN_FILE, K=gain, q0=np.asarray(lin.q0), u0=np.asarray(lin.u0))
    slowest = poles[np.argmax(poles.real)]
    print(f"wrote {GAIN_FILE.name}: K {gain.shape[0]} x {gain.shape[1]}, slowest closed-loop pole {slowest:.3f} 1/s")


if __name__ == "__main__":
    main()
