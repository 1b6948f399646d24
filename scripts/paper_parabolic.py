"""Run the paper's parabolic case end to end (same as ``flexarm paper parabolic``).

    python scripts/paper_parabolic.py -o DIR [--basis legendre] [--optimizer least_squares] [--segments N] [--quiet]

Writes DIR/summary.json, DIR/{open_loop,preshaped_pd,pd}.npz, the figures, DIR/report.md and DIR/replay.html.
"""

from __future__ import annotations

import sys

from flexarm_pin.cli import main as flexarm


def main(argv: list[str] | None = None) -> int:
    return flexarm(["paper", "parabolic", *(sys.argv[1:] if argv is None else argv)])


if __name__ == "__main__":
    sys.exit(main())
