"""``flexarm simulate``: scenario TOML -> run npz."""

from __future__ import annotations

import sys
from dataclasses import asdict

import numpy as np

from ..config import load_scenario
from ..control import TorqueTable
from ..integrate import DEFAULT_DT, DEFAULT_TOL, simulate
from ..model import ArmModel
from ..results import RunResult
from ..trajectories import ends_desired, linear_path, parabolic_path

HELP = "simulate a scenario (arm, torque table, disturbances) and save the run"


def configure(p) -> None:
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("-o", "--output", required=True, help="run file to write (.npz)")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def stderr_progress(t: float, duration: float) -> None:
    print(f"\r  t = {t:7.3f} / {duration:.3f} s", end="", file=sys.stderr, flush=True)


def desired_path(traj, arm: ArmModel):
    """The scenario's TipPath from its [trajectory] table, on the arm's first two link lengths."""
    lengths = [float(np.linalg.norm(e)) for e in np.diff(np.vstack([[0, 0], arm.ends(arm.neutral())]), axis=0)]
    if len(lengths) != 2:
        raise ValueError("a [trajectory] needs a two-link arm (the paths of eqs. 20-22 are for 2R arms)")
    make = linear_path if traj.kind == "linear" else parabolic_path
    kw = {"extension": traj.extension, "elbow": traj.elbow}
    if traj.t_f is not None:
        kw["t_f"] = traj.t_f
    return make(lengths[0], lengths[1], **kw)


def run(args) -> int:
    sc = load_scenario(args.scenario)
    arm = ArmModel.from_urdf(sc.urdf) if sc.urdf is not None else ArmModel.from_params(sc.arm)
    controller = None
    if sc.torque_table is not None:
        controller = TorqueTable.from_csv(sc.torque_table)
        if controller.n_motors != arm.n_motors:
            raise ValueError(f"torque table has {controller.n_motors} motor columns, the arm has {arm.n_motors} motors")
    path = desired_path(sc.trajectory, arm) if sc.trajectory is not None else None
    sim = sc.simulation
    traj = simulate(
        arm,
        duration=sim.duration,
        controller=controller,
        disturbances=sc.disturbances,
        output_dt=sim.output_dt,
        dt=DEFAULT_DT if sim.dt is None else sim.dt,
        tol=DEFAULT_TOL if sim.tol is None else (sim.tol or None),
        order=sim.order,
        progress=None if args.quiet else stderr_progress,
    )
    if not args.quiet and traj.wall_time_s > 0.5:
        print(file=sys.stderr)
    meta = {
        "scenario": str(args.scenario),
        "simulation": asdict(sim),
        "disturbances": asdict(sc.disturbances),
        "arm": None if sc.arm is None else asdict(sc.arm),
    }
    result = RunResult.from_trajectory(
        arm, traj, ends_desired=None if path is None else ends_desired(path, traj.t), meta=meta
    )
    result.save(args.output)
    if traj.status == "interrupted":
        print(f"flexarm simulate: interrupted at t = {traj.t[-1]:.3f} s; saved what was computed", file=sys.stderr)
        return 130
    return 0
