"""``flexarm export RUN.npz -o OUT.mat|OUT.csv``: a run file for MATLAB or a spreadsheet."""

from __future__ import annotations

HELP = "export a run file (npz) to MATLAB (.mat) or CSV"


def configure(p) -> None:
    p.add_argument("run", help="run file (.npz) written by flexarm simulate or flexarm paper")
    p.add_argument("-o", "--output", required=True, help="file to write: .mat (scipy.io) or .csv (header with units)")


def run(args) -> int:
    from flexarm_pin.report.export import export_run

    out = export_run(args.run, args.output)
    print(f"wrote {out}")
    return 0
