"""Torque steps on motor 1 of the straight arm at rest: the linear model against the nonlinear run.

Prints, per step size, the largest difference of each link's deflection (linear minus
nonlinear) relative to the largest linear deflection, over the run.  The linear response
is exact (``scipy.signal.lsim`` of a step); the nonlinear one is ``simulate`` with a tip
tolerance of 1e-7 m per N m of the step (tests/test_linearize.py does the same check on
2 x 10 rods against the Radau reference).

    python scripts/linear_vs_nonlinear.py [--segments 99] [--duration 1.0] [--torques 0.001,0.1,1,10]
"""

from __future__ import annotations

import argparse

import numpy as np
import scipy.signal

from flexarm_pin.config.files import with_segments
from flexarm_pin.design.linear import linearize, output_map
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Adaptive

OUTPUTS = ("deflections", "motor_angles")


def step_departure(arm: ArmModel, torque: float, *, duration: float, output_dt: float = 2e-3) -> tuple[np.ndarray, np.ndarray]:
    """(relative deflection departure per link, largest linear deflection per link, m)."""
    lin = linearize(arm, outputs=OUTPUTS)
    t = np.arange(round(duration / output_dt) + 1) * output_dt
    u = np.zeros((len(t), arm.n_motors))
    u[:, 0] = torque
    _, y_lin, _ = scipy.signal.lsim((lin.A, lin.B, lin.C, lin.D), u, t, interp=False)
    data = arm.create_data()
    run = simulate(
        arm, lambda t, q, v: u[0], duration=duration, output_dt=output_dt, stepping=Adaptive(tol=1e-7 * abs(torque)), data=data
    )
    y_nl = np.array([output_map(arm, OUTPUTS, q, data=data)[1] for q in run.q])
    n = arm.n_motors
    scale = np.abs(y_lin[:, :n]).max(axis=0)
    return np.abs(y_nl[:, :n] - y_lin[:, :n]).max(axis=0) / scale, scale


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=99)
    p.add_argument("--duration", type=float, default=1.0)
    p.add_argument("--torques", default="0.001,0.1,1,10")
    args = p.parse_args()
    arm = ArmModel.from_params(with_segments(ArmParams(), segments=[args.segments]))
    print(f"2 x {args.segments} rods, motors free, step on motor 1 for {args.duration:g} s")
    print("torque N m | max deflection link 1, link 2 (linear), mm | departure link 1, link 2")
    for torque in (float(x) for x in args.torques.split(",")):
        departure, scale = step_departure(arm, torque, duration=args.duration)
        print(
            f"{torque:10.3g} | {1e3 * scale[0]:10.4g} {1e3 * scale[1]:10.4g} | "
            f"{100 * departure[0]:8.3g} % {100 * departure[1]:8.3g} %"
        )


if __name__ == "__main__":
    main()
