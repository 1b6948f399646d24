"""``flexarm paper {linear,parabolic} -o DIR``: one paper case end to end (section 3).

Rigid torques, optimal pre-shaping, the closed loop of eq. 19 with friction and
cogging, the plain-PD baseline; writes DIR/summary.json, the runs, the figures,
DIR/report.md and DIR/replay.html (see ``flexarm_pin.studies.paper``).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from flexarm_pin.cli.commands.common import check_output_dir, load_arm_noting, progress_lines, resume_hint
from flexarm_pin.cli.commands.generate import parse_segments
from flexarm_pin.errors import ConfigError

HELP = "run a paper case end to end: optimal pre-shaping, PD with friction and cogging, plain-PD baseline"
# as in flexarm_pin.studies.paper, optimize and shaping, which import scipy and numba; a test checks that they agree
CASES = ("linear", "parabolic")
METHODS = ("gauss_newton", "least_squares", "nelder_mead")
BASES = ("monomial", "legendre", "bspline")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("case", choices=CASES, help="the tip path: eq. 20 (linear) or eq. 22 (parabolic)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="directory to write")
    p.add_argument("--arm", type=Path, metavar="ARM.toml", help="a two-link arm file (default: the paper's arm)")
    p.add_argument("--segments", help="rods per link: n or n1,n2 (default: the arm's, 99 for the paper)")
    p.add_argument("--t-f", type=float, metavar="S", help="task time, s (default: the paper's, 1 or 1.25)")
    p.add_argument("--extension", type=float, default=0.5, metavar="S", help="time past t_f, s (default 0.5)")
    p.add_argument("--basis", choices=BASES, default="legendre", help="correction basis (default legendre)")
    p.add_argument(
        "--degree", type=int, metavar="N_D", help="n_d of eq. 17 (default: 12 linear, 16 parabolic; the paper's: 6, 8)"
    )
    p.add_argument("--optimizer", choices=METHODS, default="gauss_newton", help="(default gauss_newton)")
    p.add_argument("--max-evaluations", type=int, metavar="K", help="simulation budget of the optimizer (per rung of t_f)")
    p.add_argument("--max-torque", metavar="T1,T2", help="bound on the peak of each pre-shaped motor torque, N m (gauss_newton)")
    p.add_argument("--workers", type=int, default=2, help="processes for the Jacobian, 0 to 2 (default 2)")
    p.add_argument(
        "--check",
        action="store_true",
        help="repeat each closed-loop run at settings 100 times tighter and record the largest link-end distance "
        "(accuracy_estimate_m in summary.json and report.md)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.config.files import with_segments
    from flexarm_pin.studies.paper import CHECKPOINT, run_case
    from flexarm_pin.studies.paper_report import write_case_report

    arm = load_arm_noting(args.arm)
    if args.segments is not None:
        arm = with_segments(arm, segments=parse_segments(args.segments))
    check_output_dir(args.output)
    max_torque = None if args.max_torque is None else parse_torques(args.max_torque)
    with resume_hint("paper", args.output / CHECKPOINT):
        result = run_case(
            args.case,
            arm=arm,
            t_f=args.t_f,
            extension=args.extension,
            basis=args.basis,
            degree=args.degree,
            optimizer=args.optimizer,
            max_evaluations=args.max_evaluations,
            max_torque=max_torque,
            workers=args.workers,
            out_dir=args.output,
            progress=progress_lines(args.quiet),
            report=write_case_report,
            check=args.check,
        )
    for line in result.warnings:
        print(f"warning: {line}", file=sys.stderr)
    if result.max_rel_tip_error_preshaped_pd is None:
        rigid = 100 * result.max_rel_tip_error_rigid_open_loop
        print(f"{args.case}: {result.warnings[0]}; tau_0 alone {rigid:.2f} %; wrote {args.output}")
        return 0
    assert result.max_rel_tip_error_pd is not None and result.max_rel_tip_error_open_loop is not None  # a feasible case
    assert result.max_rel_tip_error_zvd_pd is not None and result.cost is not None
    print(
        f"{args.case}: max relative tip error pre-shaped + PD {100 * result.max_rel_tip_error_preshaped_pd:.2f} %, "
        f"plain PD {100 * result.max_rel_tip_error_pd:.2f} %, "
        f"open loop {100 * result.max_rel_tip_error_open_loop:.2f} % "
        f"(tau_0 alone {100 * result.max_rel_tip_error_rigid_open_loop:.2f} %), "
        f"ZVD + PD {100 * result.max_rel_tip_error_zvd_pd:.2f} %; {result.optimization['status']}; "
        f"J = {result.cost:.4g}; {_estimates(result.accuracy_estimate_m)}{result.wall_time_s:.0f} s; wrote {args.output}"
    )
    return 0


def _estimates(estimates: dict | None) -> str:
    """The closing line's part on the closed loops' accuracy estimates (``--check``), "" without them."""
    if estimates is None:
        return ""
    return f"accuracy estimate up to {max(estimates.values()):.2g} m (against runs 100 times tighter); "


def parse_torques(text: str) -> tuple[float, float]:
    """``T1,T2`` (N m) as two positive finite floats, or a ValueError naming --max-torque."""
    try:
        values = tuple(float(x) for x in text.split(","))
    except ValueError as e:
        raise ConfigError(f"--max-torque must be two torques T1,T2 in N m, got {text!r}") from e
    if len(values) != 2 or not all(math.isfinite(x) and x > 0 for x in values):
        raise ConfigError(f"--max-torque must be two positive torques T1,T2 in N m, got {text!r}")
    return values
