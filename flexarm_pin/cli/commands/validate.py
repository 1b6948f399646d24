"""``flexarm validate``: run the checks of ``validation`` and write DIR/report.md with PNG plots."""

from __future__ import annotations

import sys
from pathlib import Path

from flexarm_pin.cli.commands.generate import parse_segments

HELP = "check the model against beam theory, the elastica and energy conservation; write a report"
# as in flexarm_pin.validation, which imports the integrator; a test checks that they agree
DEFAULT_SEGMENTS = (5, 10, 20, 40, 99, 200)
DEFAULT_REFERENCE_SEGMENTS = 99


def configure(p) -> None:
    p.add_argument("-o", "--output", required=True, help="directory for report.md and the figures")
    p.add_argument(
        "--segments",
        default=",".join(map(str, DEFAULT_SEGMENTS)),
        help="rod counts of the convergence studies (default: %(default)s)",
    )
    p.add_argument(
        "--reference-segments",
        type=int,
        default=DEFAULT_REFERENCE_SEGMENTS,
        help="rods per link of the single-link checks and the paper's arm (default %(default)s)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args) -> int:
    from flexarm_pin.report.validation import check_directory, write_report
    from flexarm_pin.validation import ValidationSettings, run_validation

    check_directory(Path(args.output))
    settings = ValidationSettings(segments=tuple(parse_segments(args.segments)), reference_segments=args.reference_segments)
    say = None if args.quiet else (lambda msg: print(f"  {msg} ...", file=sys.stderr, flush=True))
    report = run_validation(settings, progress=say)
    write_report(report, args.output)
    passed = sum(c.passed for c in report.checks)
    smoke = any(not c.at_sizes for c in report.checks)
    what = " (smoke run: the bands apply to the default sizes)" if smoke else ""
    print(f"{passed} of {len(report.checks)} checks within their bands{what}; report in {Path(args.output) / 'report.md'}")
    return 0
