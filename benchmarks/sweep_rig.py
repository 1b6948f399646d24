"""The rig's studies (examples/vertical_link) on 2 Dask workers against the same points run one after
another in this process (``sweep.run_point``, no Dask); prints both walls and their ratio.

``move_study.toml`` prescribes the motor (``[input] motor_angles``); ``hold_study.toml`` runs the
user's LQR (``controller = "lqr.py:make"``, imported in every worker).  Both run in a copy of the
example folder, with the LQR designed there first (needs python-control).

    python benchmarks/sweep_rig.py [--workers 2]
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flexarm_pin.cli import main as flexarm
from flexarm_pin.studies import sweep
from flexarm_pin.studies.sweep.worker import warm_worker

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "vertical_link"


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flexarm-rig-study-") as tmp:
        work = Path(tmp)
        for source in EXAMPLE.iterdir():
            if source.is_file() and source.suffix in (".toml", ".csv", ".py"):
                shutil.copy(source, work / source.name)
        lin = ["linearize", str(work / "arm.toml"), "--motor-angles", "-1.5707963", "--equilibrium"]
        if flexarm([*lin, "--outputs", "tip_position", "-o", str(work / "lin.npz")]) != 0:
            return 1
        subprocess.run([sys.executable, "lqr.py", "lin.npz"], cwd=work, check=True, capture_output=True)
        warm_worker()  # as each Dask worker is before its first point: the compiled kernels loaded
        print(f"cores {os.cpu_count()}; before: {load()}", flush=True)
        for name in ("move_study", "hold_study"):
            study = sweep.load_study(work / f"{name}.toml")
            points = study.points()
            runs = work / f"{name}_sequence"
            runs.mkdir()
            start = time.perf_counter()  # saving each run, as the study does (save_runs = true)
            records = [sweep.run_point(pt.spec, runs_dir=str(runs)) for pt in points if pt.spec is not None]
            sequential = time.perf_counter() - start
            if any(r["status"] != "ok" for r in records):
                print(f"{name}: a point failed in sequence: {[r['error'] for r in records]}", file=sys.stderr)
                return 1
            report = sweep.run_study(study, work / f"{name}_out", workers=args.workers)
            if report.failed or report.errors:
                print(f"{name}: {report.failed} failed, {report.errors} errors", file=sys.stderr)
                return 1
            cpu = sum(r["cpu_time_s"] for r in sweep.read_points(work / f"{name}_out").values())
            print(
                f"{name}: {len(points)} points; in sequence {sequential:.1f} s ({sum(r['cpu_time_s'] for r in records):.1f} "
                f"CPU s); {report.workers} workers: compute {report.compute_time_s:.1f} s ({cpu:.1f} CPU s in the workers, "
                f"ratio {sequential / report.compute_time_s:.2f}), whole run {report.wall_time_s:.1f} s with the "
                f"cluster's start (ratio {sequential / report.wall_time_s:.2f}); {load()}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
