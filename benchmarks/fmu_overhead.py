"""Cost of the arm as an FMU against one ``flexarm simulate`` of the same scenario.

The scenario: the paper's straight-line task (rigid torques tau_0 over 1.5 s) on the 2 x 20 rod
arm, friction and cogging on, the torques set at every 1 ms communication point and held over
the step.  Prints, in one run (ratios within the run are what counts on a shared machine):

1. ``flexarm simulate`` of the held torque table (``report.fmu.held_torque_table``): in-process
   (``integrate.simulate``) and as the command (a subprocess, Python start-up and imports included);
2. the FMU run by FMPy in this process (``fmpy.simulate_fmu``: unpacking, instantiation, 1500
   ``doStep``), and the same co-simulation without the FMI layer (``simulation.cosim``, a loop
   over ``ArmCosimulation.step``); with adaptive steps both as the FMU runs by default (the
   stepper's history restarted where a torque changed, ``restart_at_jumps``) and continued across
   every point (``restart_at_jumps = false``);
3. the co-simulation as a new ``integrate.simulate`` per communication step from the state
   reached, the way an FMU runs an integrator that cannot be continued at all;
4. for fixed 1 ms steps (``tol = 0``, where the FMU and the command take the same steps) and for
   the default adaptive steps: best wall of ``--repeats``, integrator steps, the ratios to the
   in-process ``simulate``, and the largest tip difference from the command's run and from a
   reference (fixed steps of 1/128 ms on the held table).

    python benchmarks/fmu_overhead.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import read_arm_file
from flexarm_pin.control.rigid import RigidFeedforward
from flexarm_pin.control.trajectories import linear_path
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.report.fmu import build_fmu, held_torque_table
from flexarm_pin.simulation.cosim import ArmCosimulation, HeldInput
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Adaptive, Fixed

H = 1e-3  # s, communication step
DURATION = 1.5  # s
ARM = "[[links]]\nsegments = 20\n[[links]]\nsegments = 20\n"


def best(repeats: int, run):
    """(result, best wall time in s) of ``repeats`` calls of ``run()``."""
    walls, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = run()
        walls.append(time.perf_counter() - t0)
    return out, min(walls)


def cosim_tips(arm, t, tau, stepping, dist, restart_at_jumps=True):
    co = ArmCosimulation(arm, disturbances=dist, stepping=stepping, restart_at_jumps=restart_at_jumps)
    co.start(t[0], tau[0])
    tips = [co.outputs()["tip_x"], co.outputs()["tip_y"]]
    out = [tips]
    for k in range(len(t) - 1):
        co.step(t[k], t[k + 1] - t[k], tau[k])
        o = co.outputs()
        out.append([o["tip_x"], o["tip_y"]])
    return np.array(out), co.n_steps


def restarted_tips(arm, t, tau, stepping, dist):
    """A new ``simulate`` over every communication step, from the state the last one reached."""
    held = HeldInput(arm.n_motors)
    q, v, z = arm.neutral(), np.zeros(arm.nv), np.zeros(arm.n_motors)
    out, steps = [arm.ends(q)[-1]], 0
    for k in range(len(t) - 1):
        held.u[:] = tau[k]
        h = t[k + 1] - t[k]
        run = simulate(arm, held, duration=h, disturbances=dist, stepping=stepping, output_dt=h, q0=q, v0=v, z0=z, signals=False)
        q, v, z = run.q[-1], run.v[-1], run.z[-1]
        out.append(run.ends[-1, -1])
        steps += run.n_steps
    return np.array(out), steps


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    import fmpy

    work = Path(tempfile.mkdtemp(prefix="fmu_overhead_"))
    (work / "arm.toml").write_text(ARM)
    arm = ArmModel.from_params(read_arm_file(work / "arm.toml").arm)
    t = np.arange(round(DURATION / H) + 1) * H
    feedforward = RigidFeedforward(arm, linear_path.for_arm(arm), sample_dt=H)
    tau = np.array([feedforward(tk, None, None) for tk in t])
    table = held_torque_table(t, tau)
    table.to_csv(work / "held.csv")
    dist = Disturbances.paper()
    t0 = time.perf_counter()
    build_fmu(work / "arm.toml", work / "arm.fmu")
    print(f"flexarm fmu (build): {time.perf_counter() - t0:.2f} s wall")
    signals = np.zeros(len(t), dtype=[("time", float), ("tau_1", float), ("tau_2", float)])
    signals["time"], signals["tau_1"], signals["tau_2"] = t, tau[:, 0], tau[:, 1]
    reference = simulate(arm, table, duration=DURATION, disturbances=dist, stepping=Fixed(H / 128), output_dt=H).ends[:, -1]
    print(f"2 x 20 rods, {DURATION} s, friction and cogging, torques held over {H * 1e3:g} ms communication steps")
    for label, stepping, start in (
        ("fixed 1 ms steps (tol = 0)", Fixed(H), {"tol": 0.0, "dt": H}),
        ("adaptive steps (defaults)", Adaptive(), {}),
    ):
        tol_line = "tol = 0\ndt = 0.001\n" if isinstance(stepping, Fixed) else ""
        (work / "sc.toml").write_text(
            f'arm = "arm.toml"\n[simulation]\nduration = {DURATION}\noutput_dt = {H}\n{tol_line}'
            '[input]\ntorque_table = "held.csv"\n[disturbances]\nfriction = true\ncogging = true\n'
        )
        run, w_sim = best(
            args.repeats, lambda s=stepping: simulate(arm, table, duration=DURATION, disturbances=dist, stepping=s, output_dt=H)
        )
        cli = [sys.executable, "-m", "flexarm_pin.cli", "simulate", "sc.toml", "-o", "run.npz", "--quiet"]
        _, w_cli = best(args.repeats, lambda c=cli: subprocess.run(c, cwd=work, check=True, capture_output=True))
        start_values = {"friction": True, "cogging": True, **start}
        result, w_fmu = best(
            args.repeats,
            lambda sv=start_values: fmpy.simulate_fmu(
                str(work / "arm.fmu"), stop_time=DURATION, output_interval=H, input=signals, start_values=sv,
                output=["tip_x", "tip_y"],
            ),
        )  # fmt: skip
        fmu_tip = np.column_stack([result["tip_x"], result["tip_y"]])
        continued, w_fmu_c = best(
            args.repeats,
            lambda sv=start_values: fmpy.simulate_fmu(
                str(work / "arm.fmu"), stop_time=DURATION, output_interval=H, input=signals,
                start_values={**sv, "restart_at_jumps": False}, output=["tip_x", "tip_y"],
            ),
        )  # fmt: skip
        fmu_tip_c = np.column_stack([continued["tip_x"], continued["tip_y"]])
        (co_tip, co_steps), w_co = best(args.repeats, lambda s=stepping: cosim_tips(arm, t, tau, s, dist))
        (_, co_steps_c), _ = best(1, lambda s=stepping: cosim_tips(arm, t, tau, s, dist, restart_at_jumps=False))
        (re_tip, re_steps), w_re = best(1, lambda s=stepping: restarted_tips(arm, t, tau, s, dist))
        tip = run.ends[:, -1]
        print(f"\n{label}")
        print(f"  {'':34s} {'wall s':>8s} {'/ simulate':>10s} {'steps':>7s} {'|tip - simulate| m':>19s} {'|tip - ref| m':>14s}")
        rows = (
            ("simulate (in process)", w_sim, run.n_steps, tip),
            ("flexarm simulate (command)", w_cli, run.n_steps, tip),
            ("FMU through FMPy", w_fmu, co_steps, fmu_tip),
            ("FMU, restart_at_jumps = false", w_fmu_c, co_steps_c, fmu_tip_c),
            ("co-simulation, no FMI layer", w_co, co_steps, co_tip),
            ("new simulate per step (1 run)", w_re, re_steps, re_tip),
        )
        for name, wall, steps, x in rows:
            d_sim = np.max(np.abs(x - tip))
            d_ref = np.max(np.abs(x - reference))
            print(f"  {name:34s} {wall:8.3f} {wall / w_sim:10.2f} {steps:7d} {d_sim:19.3g} {d_ref:14.3g}")
        print(f"  ratio FMU / flexarm simulate (command): {w_fmu / w_cli:.2f}")
        print(f"  ratio FMU / simulate (in process): {w_fmu / w_sim:.2f}; FMI layer alone: {w_fmu / w_co:.2f}")
        print(f"  ratio new simulate per step / co-simulation: {w_re / w_co:.2f} ({re_steps / co_steps:.2f} x the steps)")


if __name__ == "__main__":
    main()
