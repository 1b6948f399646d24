"""Cost of prescribed motor motion against a torque-driven run of the same arm and motion.

Prints, in one run (ratios within the run are what counts on a shared machine):

1. the cost of one ``pin.aba`` call on the arm;
2. a torque-driven run: the paper's arm (2 x 99 rods by default) driven 1.5 s by the rigid
   torques of the straight-line case (a torque table), no friction or cogging;
3. a prescribed-motion run of the same arm along the same motion: motor 1 follows the
   torque-driven run's hub angle (sampled every 1 ms, C2 cubic spline) exactly, motor 2
   stays torque-driven by its column of the table.  (Prescribing the elbow too works, but
   makes an ill-conditioned comparison: the elbow joint carries the last rod of link 1,
   about 1e-7 kg m^2 about it, so the interpolation error of tabulated elbow angles moves
   the drive torque by percent; the hub is well conditioned.)
4. for each: wall time per simulated second (best of ``--repeats``), steps, ABA-equivalents
   per simulated second and per step; the ratio of the wall times; how closely the
   prescribed run reproduces the torque-driven one (tip, and drive torque against the table).

    python benchmarks/prescribed_motion.py [--segments 99] [--repeats 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import aba_seconds, paper_motion

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.prescribed import AngleTable, PrescribedMotion


def best_run(repeats: int, **kw):
    """The run with the smallest wall time of ``repeats`` identical runs, and that wall time, s."""
    runs = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        run = simulate(**kw)
        runs.append((time.perf_counter() - t0, run))
    wall, run = min(runs, key=lambda r: r[0])
    return run, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--segments", type=int, default=99, help="rods per link (default 99)")
    parser.add_argument("--repeats", type=int, default=3, help="runs of each kind; the fastest counts (default 3)")
    args = parser.parse_args()

    arm = ArmModel.from_params(paper_arm(segments=args.segments))
    table, duration = paper_motion(arm)
    aba = aba_seconds(arm)
    print(f"arm: 2 x {args.segments} rods, nv = {arm.nv}; one pin.aba {aba * 1e6:.1f} us; {duration:g} s simulated")

    torque_run, torque_wall = best_run(args.repeats, arm=arm, duration=duration, controller=table)
    motion = PrescribedMotion((0,), AngleTable(torque_run.t, torque_run.q[:, arm.motor_v[0]]))
    prescribed_run, prescribed_wall = best_run(args.repeats, arm=arm, duration=duration, prescribed=motion, controller=table)

    print(f"{'run':<20} {'wall s/sim s':>12} {'steps':>7} {'ABA-eq/sim s':>13} {'ABA-eq/step':>12}")
    for name, run, wall in (("torque-driven", torque_run, torque_wall), ("prescribed motion", prescribed_run, prescribed_wall)):
        per_second = wall / duration
        print(f"{name:<20} {per_second:12.4f} {run.n_steps:7d} {per_second / aba:13.0f} {wall / run.n_steps / aba:12.2f}")
    print(f"ratio prescribed / torque-driven wall time: {prescribed_wall / torque_wall:.3f}")
    tip_t, tip_p = arm.ends_trajectory(torque_run.q)[:, -1], arm.ends_trajectory(prescribed_run.q)[:, -1]
    print(f"largest tip difference between the two runs: {np.max(np.linalg.norm(tip_t - tip_p, axis=1)):.2e} m")
    tau = np.array([table(t)[0] for t in prescribed_run.t])
    rel = np.max(np.abs(prescribed_run.u[:, 0] - tau)) / np.max(np.abs(tau))
    print(f"largest hub drive torque difference from the torque table: {rel:.2e} of its peak")
    late = prescribed_run.t > 0.01
    rel_late = np.max(np.abs(prescribed_run.u[late, 0] - tau[late])) / np.max(np.abs(tau))
    print(
        f"  after the first 10 ms: {rel_late:.2e} (the rigid torque starts like sqrt(t): a cubic spline"
        " through 1 ms samples of the hub angle cannot follow its acceleration there)"
    )


if __name__ == "__main__":
    main()
