"""The paper's straight-line case with friction and cogging: plain PD, tau_0 + PD, tau_0 + LQG, ZVD + PD, pre-shaped + PD.

Prints, per controller, the maximum relative tip error, the peak motor torques, the
settling time (last time the relative tip error exceeds 1 %) and the final error, and
the LQG's stability margins on the linear models along the path.  Pre-shaped + PD is
read from the output directory of ``flexarm paper linear -o DIR`` (``--paper-dir``).

    python scripts/lqg_study.py [--segments 99] [--paper-dir DIR] [--flexible-modes 16] [--extension 0.5]
"""

from __future__ import annotations

import argparse

import numpy as np

from flexarm_pin.config.files import with_segments
from flexarm_pin.control.trajectories import joint_desired
from flexarm_pin.design.linear import linearize, motor_configuration
from flexarm_pin.design.lqg import MEASURED
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.studies.lqg_study import FLEXIBLE_MODES, SETTLED, compare_on_line
from flexarm_pin.studies.paper import case_path


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=99)
    p.add_argument("--paper-dir", help="output of flexarm paper linear (for pre-shaped + PD)")
    p.add_argument("--flexible-modes", type=int, default=FLEXIBLE_MODES)
    p.add_argument("--extension", type=float, default=0.5, help="s past t_f (pre-shaped + PD keeps its own)")
    args = p.parse_args()
    params = with_segments(ArmParams(), segments=[args.segments])
    rows, _, design = compare_on_line(
        params, paper_dir=args.paper_dir, flexible_modes=args.flexible_modes, extension=args.extension
    )
    arm = ArmModel.from_params(params)
    path = case_path("linear", params, extension=args.extension)
    print(
        f"2 x {args.segments} rods, straight line (t_f = {path.t_f:g} s, window {path.t_f + path.extension:g} s), "
        "friction and cogging on"
    )
    print(f"LQG: {design.model.n_states} states ({args.flexible_modes} flexible modes), T_s = {1e3 * design.sample_time:g} ms")
    radius = []
    for s in np.linspace(0.0, 1.0, 5):
        theta = joint_desired(path, np.array([s * path.t_f]))[0][0]
        full = linearize(arm, q=motor_configuration(arm, theta), outputs=(*MEASURED, "tip_position"))
        radius.append(np.abs(design.closed_loop_poles(full)).max())
    print(
        "spectral radius of the sampled loop on the full linear model at 0, 1/4 .. 1 of the path: "
        + ", ".join(f"{r:.5f}" for r in radius)
    )
    print(f"controller       | max rel tip error | peak torques N m | settled (< {100 * SETTLED:g} %) at | final error")
    for r in rows:
        settle = "not in the window" if r.settling_time_s is None else f"{r.settling_time_s:.3f} s"
        settle = "never above" if r.settling_time_s == 0.0 else settle
        torques = ", ".join(f"{x:.2f}" for x in r.peak_torque)
        print(
            f"{r.controller:16s} | {100 * r.max_rel_tip_error:16.2f} % | {torques:16s} | {settle:17s} | "
            f"{100 * r.final_rel_tip_error:.3f} %"
        )


if __name__ == "__main__":
    main()
