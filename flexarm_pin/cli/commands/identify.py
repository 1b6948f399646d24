"""``flexarm identify CONFIG.toml -o DIR``: fit arm and sensor parameters to measured records.

Writes DIR/identified.toml (the fitted arm), DIR/fit.json and DIR/report.md with its figures
(``identify_outputs``); a rerun after Ctrl-C resumes from DIR/identify_checkpoint.json.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from flexarm_pin.cli.commands.common import add_note, check_output_dir, progress_lines, resume_hint

HELP = "fit the arm's parameters (EI, damping, payload, sensor gains) to measured records"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("config", type=Path, help="identification config (TOML)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="directory to write")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.identify.config import load_identify
    from flexarm_pin.identify.outputs import CHECKPOINT, identify_to_dir

    check_output_dir(args.output)
    spec = load_identify(args.config)
    add_note(spec.arm_note)
    for note in spec.notes:
        add_note(note)
    with resume_hint("identify", args.output / CHECKPOINT):
        summary = identify_to_dir(spec, args.output, progress=progress_lines(args.quiet))
    prefit = summary["prefit"]
    if not prefit["applied"] and prefit["reason"] != "off":
        print(f"note: the modal pre-fit was skipped: {prefit['reason']}", file=sys.stderr)
    for line in summary["warnings"]:
        print(f"warning: {line}", file=sys.stderr)
    values = ", ".join(
        f"{p['key']} = {p['value']:.5g} ({100 * p['relative_standard_error']:.2g} %)" for p in summary["parameters"]
    )
    fit = summary["fit"]
    counts = f"{fit['simulations']} simulations, {fit['iterations']} iterations, {fit['wall_time_s']:.0f} s"
    print(f"{fit['status']}: {values}; {counts}; wrote {args.output}")
    return 0
