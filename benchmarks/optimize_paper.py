"""Wall time of the paper's two cases end to end, and as a ratio to one simulation of the same arm.

    python benchmarks/optimize_paper.py [--cases linear,parabolic] [--segments 99] [--optimizer gauss_newton]
                                        [--tolerance 1e-3] [--no-outputs]

For each case, on the paper's arm: the wall time of one simulation (the open-loop
run under tau_0 with the integrator's defaults, the shortest of three after a warm-up
run), then the whole
pipeline of ``flexarm paper`` (``paper.run_case``: rigid torques, optimization,
open loop, pre-shaped + PD and plain PD with friction and cogging, and, unless
``--no-outputs``, the figures, report and replay).  Prints the wall times, the
machine-independent ratio pipeline wall / one simulation, the optimizer's
simulations and Jacobians, the tip errors, where the wall went (set-up, rigid run and
optimization; the runs after it, with the figures and saved runs; the replay), and the
load average before each case (the machine is shared: walls are inflated by the load,
the ratio much less).  ``--markdown`` also prints the run as a row of the pipeline table of
docs/performance.md, for a maintainer to paste there.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from threadpoolctl import threadpool_limits

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.preshape.optimize import METHODS, ShapingProblem
from flexarm_pin.preshape.shaping import make_basis
from flexarm_pin.studies.paper import CASES, DEFAULT_DEGREE, case_path, run_case
from flexarm_pin.studies.paper_report import write_case_report


@threadpool_limits.wrap(limits=1, user_api="blas")  # as in run_case
def one_simulation(arm: ArmModel, params, case: str, *, repeats: int = 3) -> float:
    """Wall of one open-loop run of the case under tau_0: the shortest of ``repeats`` after a warm-up run, s.

    The shortest, because the machine is shared: the others carry more of its load.
    """
    path = case_path(case, params)
    problem = ShapingProblem.from_path(arm, path, make_basis("legendre", degree=DEFAULT_DEGREE[case], t_f=path.t_f))
    x = np.zeros(problem.n_parameters)
    data = arm.create_data()
    problem.simulate(arm, x, data=data)
    walls = []
    for _ in range(repeats):
        start = time.perf_counter()
        problem.simulate(arm, x, data=data)
        walls.append(time.perf_counter() - start)
    return min(walls)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--cases", default=",".join(CASES), help="comma-separated (default: both)")
    p.add_argument("--segments", type=int, default=99, help="rods per link (default 99, the paper's)")
    p.add_argument("--optimizer", choices=METHODS, default="gauss_newton")
    p.add_argument("--tolerance", type=float, default=1e-3, help="the optimizer's relative tolerance on J")
    p.add_argument("--no-outputs", action="store_true", help="time the pipeline without figures, report and replay")
    p.add_argument("--markdown", action="store_true", help="also print the run as a row of docs/performance.md's table")
    args = p.parse_args(argv)
    cases = args.cases.split(",")
    for case in cases:
        if case not in CASES:
            p.error(f"unknown case {case!r}")
    os.environ.setdefault("MPLBACKEND", "Agg")
    params = paper_arm(segments=args.segments)
    arm = ArmModel.from_params(params)
    print(
        f"arm: 2 x {args.segments} rods; optimizer {args.optimizer}, tolerance {args.tolerance:g}; "
        f"outputs {'off' if args.no_outputs else 'on'}"
    )
    print(f"load average at start: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores)")
    header = f"{'case':10s} {'load':>5s} {'sim [s]':>8s} {'pipeline [s]':>12s} {'optimize [s]':>12s} {'ratio':>6s}"
    header += f" {'sims':>5s} {'jacs':>5s} {'pre-shaped+PD':>13s} {'open loop':>9s} {'tau_0':>7s} {'plain PD':>8s}"
    print(header + f" {'to runs [s]':>11s} {'runs+figs [s]':>13s} {'replay [s]':>10s}  status")
    total, ratios, cells, loads = 0.0, [], [], []
    for case in cases:
        load = os.getloadavg()[0]
        sim = one_simulation(arm, params, case)
        marks: dict[str, float] = {}

        def mark(line: str, marks=marks) -> None:
            for stage in ("simulating", "writing the replay"):
                if line.startswith(stage):
                    marks.setdefault(stage, time.perf_counter())

        with tempfile.TemporaryDirectory() as tmp:
            start = time.perf_counter()
            s = run_case(
                case, arm=params, optimizer=args.optimizer, tolerance=args.tolerance, out_dir=None if args.no_outputs else tmp,
                progress=mark, report=write_case_report,
            ).to_summary()  # fmt: skip
            wall = time.perf_counter() - start
        total += wall
        ratios.append(wall / sim)
        cells.append(f"{wall:.1f} s, {wall / sim:.1f}")
        loads.append(load)
        runs_at = marks.get("simulating", start + wall)
        replay_at = marks.get("writing the replay", start + wall)
        opt = s["optimization"]
        print(
            f"{case:10s} {load:5.2f} {sim:8.3f} {wall:12.2f} {opt['wall_time_s']:12.2f} {wall / sim:6.1f} "
            f"{opt['simulations']:5d} {opt['jacobians']:5d}"
            f" {100 * s['max_rel_tip_error_preshaped_pd']:12.2f}% {100 * s['max_rel_tip_error_open_loop']:8.2f}%"
            f" {100 * s['max_rel_tip_error_rigid_open_loop']:6.2f}% {100 * s['max_rel_tip_error_pd']:7.2f}%"
            f" {runs_at - start:11.2f} {replay_at - runs_at:13.2f} {start + wall - replay_at:10.2f}  {opt['status']}",
            flush=True,
        )
    print(
        f"all cases: {total:.1f} s together, ratios {', '.join(f'{r:.1f}' for r in ratios)}; "
        f"load average at the end: {' '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    if args.markdown:
        print(markdown_row(cells, loads, total, outputs=not args.no_outputs))
    return 0


def markdown_row(cells: list[str], loads: list[float], total: float, *, outputs: bool) -> str:
    """The run as a row of docs/performance.md's pipeline table: what ran, at which commit, the load, the cases."""
    done = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=False)
    commit = done.stdout.strip() or "no git"
    what = "whole pipeline with figures, report, replay" if outputs else "the pipeline without figures, report, replay"
    load = f"{min(loads):.1f}" if max(loads) - min(loads) < 0.05 else f"{min(loads):.1f}-{max(loads):.1f}"
    return f"| {what} (`{commit}`, {time.strftime('%Y-%m-%d')}) | {load} | {' | '.join(cells)} | {total:.1f} s |"


if __name__ == "__main__":
    sys.exit(main())
