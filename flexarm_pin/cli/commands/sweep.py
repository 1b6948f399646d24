"""``flexarm sweep STUDY.toml -o DIR``: a parameter sweep or Monte Carlo study on Dask.

Thin: study file -> ``sweep.load_study`` -> ``sweep.run_study`` (a LocalCluster, or
``--scheduler`` for an existing Dask cluster) -> DIR/points, DIR/results.csv, DIR/plots.
Rerunning the same command resumes: finished points are not recomputed.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from flexarm_pin.cli.commands.common import add_note, check_output_dir, progress_lines
from flexarm_pin.errors import ConfigError

HELP = "run a parameter sweep or Monte Carlo study (simulate or the paper's pipeline at every point) on Dask"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("study", type=Path, help="study TOML file")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="directory to write (resumed if it exists)")
    p.add_argument(
        "--scheduler", metavar="ADDRESS", help="an existing Dask scheduler, e.g. tcp://host:8786 (default: a local cluster)"
    )
    p.add_argument(
        "--workers", type=int, metavar="N", help="local worker processes (default: one per core, fewer if memory is short)"
    )
    p.add_argument("--retry-failed", action="store_true", help="recompute the points recorded as failed")
    p.add_argument("--dry-run", action="store_true", help="print the points and their keys as JSON lines; run nothing")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.studies.sweep import load_study, run_study

    study = load_study(args.study)
    add_note(study.arm_note)
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("give --scheduler or --workers, not both (an existing cluster has its own workers)")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    check_output_dir(args.output)
    if args.dry_run:
        for p in study.points():
            print(json.dumps({"point": p.index, "key": p.key, "values": p.values, "error": p.error}))
        return 0
    report = run_study(
        study,
        args.output,
        scheduler=args.scheduler,
        workers=args.workers,
        retry_failed=args.retry_failed,
        progress=progress_lines(args.quiet),
    )
    print(
        f"{study.name}: {report.total} points, {report.computed} computed, {report.reused} reused, "
        f"{report.failed} failed, {report.errors} errors; {report.wall_time_s:.0f} s; wrote {report.table}"
    )
    return 0
