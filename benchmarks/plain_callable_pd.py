"""A plain-callable PD against the same PD with declared gains, and a stall, on the paper's arm.

Prints, in one run:

1. the paper's plain-PD baseline (eq. 19 without feedforward: K_P = (25, 22) N m/rad,
   K_D = (4.2, 2.2) N m s/rad on the rigid joint path of the straight-line case),
   friction and cogging on, 1.5 s at the default settings, as ``control.JointPD`` (gains
   declared to the implicit step) and as a plain ``lambda t, q, v: ...`` doing the same
   arithmetic (gains estimated by finite differences): wall time, steps, ABA-equivalents
   per simulated second (wall time over one ``pin.aba`` on the arm; the fastest of 3
   alternated runs), their ratio, and the largest difference of the link ends over the run;
2. a controller the integrator cannot linearize (stiff rate feedback on the pseudo-joint
   before the elbow motor): the wall time until it stops with its diagnosis.

    python benchmarks/plain_callable_pd.py [--segments 99]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from common import aba_seconds

from flexarm_pin.control.controllers import JointPD, JointReference
from flexarm_pin.control.trajectories import joint_desired, linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import SimulationStalled, simulate

DURATION = 1.5  # s
REPEATS = 3  # timings per controller
KP, KD_PD = (25.0, 22.0), (4.2, 2.2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--segments", type=int, default=99, help="rods per link (default 99, the paper's)")
    args = parser.parse_args()
    arm = ArmModel.from_params(paper_arm(segments=args.segments))
    t = np.arange(int(DURATION / 1e-3) + 1) * 1e-3
    theta, dtheta, _ = joint_desired(linear_path(0.5, 0.5), t)
    pd = JointPD(JointReference(t, theta, dtheta), arm.motor_v, kp=KP, kd=KD_PD)
    motors = arm.motor_v
    kp, kd = np.array(KP), np.array(KD_PD)

    def plain(tk, q, v):  # the README's plain callable: the same PD, no declared gains
        theta_d, dtheta_d = pd.reference(tk)
        return kp * (theta_d - q[motors]) + kd * (dtheta_d - v[motors])

    print(f"paper arm, 2 x {args.segments} rods, plain-PD baseline, friction and cogging, {DURATION} s, default settings")
    simulate(arm, duration=0.01, controller=pd)  # compile the stepper's kernels outside the timings
    aba = aba_seconds(arm)
    print(f"  one pin.aba: {1e6 * aba:.1f} us")
    data = arm.create_data()  # built once, outside the timings
    controllers = {"declared gains (JointPD)": pd, "plain callable (gains by finite differences)": plain}
    walls: dict[str, list[float]] = {name: [] for name in controllers}
    runs = {}
    for _ in range(REPEATS):  # alternated, the fastest of each kept: the machine is shared
        for name, controller in controllers.items():
            start = time.perf_counter()
            runs[name] = simulate(arm, controller, duration=DURATION, disturbances=Disturbances.paper(), data=data)
            walls[name].append(time.perf_counter() - start)
    for name, run in runs.items():
        wall = min(walls[name])
        runs[name] = (run, wall)
        per_s = wall / DURATION
        print(f"  {name:46s} wall {wall:6.2f} s, {run.n_steps} steps, {per_s:.3f} s wall = {per_s / aba:.0f} ABA per simulated s")
    (declared, wall_d), (plain_run, wall_p) = runs.values()
    gap = np.max(np.linalg.norm(arm.ends_trajectory(declared.q) - arm.ends_trajectory(plain_run.q), axis=-1))
    print(
        f"  wall ratio plain / declared: {wall_p / wall_d:.2f} (target <= 3); "
        f"largest link-end difference {gap:.3g} m (target <= 1e-5)"
    )

    pseudo = arm.motor_v[1] - 1  # the last pseudo-joint of link 1, just before the elbow motor

    def stiff(tk, q, v):
        return np.array([1.0, -100.0 * v[pseudo]])

    start = time.perf_counter()
    try:
        simulate(arm, stiff, duration=DURATION, data=data)
        print("  stiff pseudo-joint feedback: ran to the end (no stall)")
    except SimulationStalled as e:
        print(f"  stiff pseudo-joint feedback: stopped after {time.perf_counter() - start:.2f} s of wall (target <= 30 s): {e}")


if __name__ == "__main__":
    main()
