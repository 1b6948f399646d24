"""The same 8-point study on a LocalCluster of 1 and of 2 Dask workers; prints the speed-up.

Each point simulates the paper's linear motion on the paper's 2 x 99-rod arm (rigid
feedforward plus collocated PD, friction and cogging on) with fixed steps of 0.2 ms,
so that every point costs the same (a few seconds) and the scheduling overhead is
small; the points differ only in the payload mass.  The speed-up is measured on the
compute phase (first point submitted to last point finished, workers started and warm)
and, for reference, on the whole ``run_study`` call (cluster start and plots included).

    python benchmarks/sweep_speedup.py [--points 8] [--workers 2] [--dt 2e-4]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

from flexarm_pin.studies import sweep

STUDY = """\
[study]
name = "speedup"
run = "simulate"

[base]
trajectory = {{ kind = "linear", t_f = 1.5, extension = 0.5 }}
control = {{ feedforward = "rigid", kp = [25.0, 22.0], kd = [4.2, 2.2] }}
disturbances = {{ friction = true, cogging = true }}
simulation = {{ tol = 0.0, dt = {dt}, output_dt = 0.002 }}

[parameters]
"arm.payload.mass" = {{ start = 0.0, stop = 0.35, num = {points} }}
"""


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--points", type=int, default=8)
    p.add_argument("--workers", type=int, default=2, help="the larger cluster (compared with 1 worker)")
    p.add_argument("--dt", type=float, default=2e-4, help="fixed step, s (sets the cost of a point)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flexarm-speedup-") as tmp:
        tmp = Path(tmp)
        path = tmp / "study.toml"
        path.write_text(STUDY.format(points=args.points, dt=args.dt))
        study = sweep.load_study(path)
        print(f"{args.points} points, 2 x 99 rods, cores {os.cpu_count()}; before: {load()}", flush=True)
        reports, per_point_time = {}, {}
        for n in (1, args.workers):
            r = sweep.run_study(study, tmp / f"out{n}", workers=n)
            if r.failed or r.errors or r.computed != args.points:
                print(f"{n} workers: {r.failed} failed, {r.errors} errors of {r.computed}", file=sys.stderr)
                return 1
            reports[n] = r
            records = sweep.read_points(tmp / f"out{n}").values()
            per_point = sum(rec["wall_time_s"] for rec in records) / args.points
            cpu = sum(rec["cpu_time_s"] for rec in records)
            per_point_time[n] = per_point
            print(
                f"{n} worker(s): compute {r.compute_time_s:6.1f} s, whole run {r.wall_time_s:6.1f} s, "
                f"{per_point:.2f} s per point, workers busy {cpu / r.compute_time_s:.2f} cores on average; {load()}",
                flush=True,
            )
        one, many = reports[1], reports[args.workers]
        speedup = one.compute_time_s / many.compute_time_s
        # what the speed-up would be if the points ran as fast on n busy cores as on one:
        # the gap to it is the scheduling overhead, the gap from it to n is CPU contention
        ideal = args.workers * per_point_time[1] / per_point_time[args.workers]
        print(
            f"speed-up {args.workers} vs 1 workers: {speedup:.2f} (compute), {one.wall_time_s / many.wall_time_s:.2f} "
            f"(whole run); a point took {per_point_time[args.workers] / per_point_time[1]:.2f}x as long with "
            f"{args.workers} workers, so {ideal:.2f} is the most contention allows (scheduling efficiency {speedup / ideal:.0%})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
