"""Cost of the linear-design tools on the paper's arm, in one run (ratios are what counts).

Prints, per rods per link:

1. ``linearize`` (Pinocchio's ABA derivatives plus the exact torque derivatives) against
   central finite differences of the nonlinear right-hand side (2 (2 nv) ABA calls), both
   on one scratch ``pin.Data``, as wall time and as ABA-equivalents, their largest relative
   disagreement, and what creating that Data costs (``ArmModel.create_data``: the default
   when none is passed);
2. on the 2 x 99 arm: modal truncation, the LQG design, and the straight-line closed loops
   (wall time per simulated second of plain PD and of tau_0 + LQG, whose explicit sampled
   feedback makes the stepper take more steps).

    python benchmarks/linear_design.py [--rods 10,25,50,99]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import aba_seconds

from flexarm_pin.config.files import with_segments
from flexarm_pin.design.linear import linearize
from flexarm_pin.design.reduce import modal_truncation
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.dynamics import forward_dynamics
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.studies.lqg_study import compare_on_line, paper_lqg

H = 1e-6


def finite_difference_jacobian(arm: ArmModel, data) -> np.ndarray:
    nv = arm.nv
    y0 = np.zeros(2 * nv)
    u = np.zeros(arm.n_motors)
    z = np.zeros(arm.n_motors)
    dist = Disturbances()

    def f(y):
        return np.concatenate([y[nv:], forward_dynamics(arm, y[:nv], y[nv:], u, z, dist, data)])

    return np.column_stack([(f(y0 + H * e) - f(y0 - H * e)) / (2 * H) for e in np.eye(2 * nv)])


def timed(fn, repeats: int = 3):
    best, out = np.inf, None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rods", default="10,25,50,99")
    args = p.parse_args()
    print(
        "rods/link | nv  | one ABA us | linearize ms (ABA-eq) | finite differences ms (ABA-eq) | ratio | max rel diff | Data ms"
    )
    for rods in (int(x) for x in args.rods.split(",")):
        arm = ArmModel.from_params(with_segments(ArmParams(), segments=[rods]))
        aba = aba_seconds(arm)
        t_data, data = timed(arm.create_data)
        t_lin, lin = timed(lambda arm=arm, data=data: linearize(arm, data=data))
        t_fd, A_fd = timed(lambda arm=arm, data=data: finite_difference_jacobian(arm, data), repeats=1)
        diff = np.abs(A_fd - lin.A).max() / np.abs(lin.A).max()
        print(
            f"{rods:9d} | {arm.nv:3d} | {1e6 * aba:10.2f} | {1e3 * t_lin:9.2f} ({t_lin / aba:7.0f}) | "
            f"{1e3 * t_fd:15.2f} ({t_fd / aba:7.0f}) | {t_fd / t_lin:5.1f} | {diff:.1e} | {1e3 * t_data:.1f}"
        )
    params = ArmParams()
    arm = ArmModel.from_params(params)
    full = linearize(arm, outputs=("motor_angles", "root_moments", "tip_position"))
    t_red, _ = timed(lambda: modal_truncation(full, flexible_modes=16))
    t_des, _ = timed(lambda: paper_lqg(arm, theta_mid=np.array([-0.51, 1.96])))
    print(
        f"2 x 99: modal truncation to 16 flexible modes {1e3 * t_red:.1f} ms; LQG design (linearize, reduce, gains) {t_des:.2f} s"
    )
    t0 = time.perf_counter()
    _, runs, _ = compare_on_line(params)
    total = time.perf_counter() - t0
    for name, run in runs.items():
        seconds = float(run.t[-1])
        print(f"  {name:12s}: {run.wall_time_s / seconds:.3f} s wall per simulated s, {run.n_steps} steps")
    print(f"  whole comparison {total:.1f} s")


if __name__ == "__main__":
    main()
