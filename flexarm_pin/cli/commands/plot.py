"""``flexarm plot RUN.npz -o DIR``: the figures of one run as PNG files (headless)."""

from __future__ import annotations

from pathlib import Path

from flexarm_pin.cli.commands.common import check_output_dir
from flexarm_pin.errors import ConfigError

HELP = "plot a run: tip path, stroboscopic shapes, motor angles, deflections, torques, every signal it holds (PNG)"


def configure(p) -> None:
    p.add_argument("run", help="run file (.npz)")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="directory for the PNG files")
    p.add_argument("--shapes", type=int, default=9, help="arm shapes in the stroboscopic figure (default 9)")


def run(args) -> int:
    check_output_dir(args.output)
    if args.shapes < 2:
        raise ConfigError(f"--shapes must be at least 2, got {args.shapes}")
    from flexarm_pin.simulation.results import RunResult

    run_result = RunResult.load(args.run)
    import numpy as np

    with np.load(args.run, allow_pickle=False) as f:  # its further time series (RunResult keeps only its fields)
        file_arrays = {k: f[k] for k in f.files if k not in ("meta", "urdf")}
    from flexarm_pin.report.run_figures import missing_figures, write_run_figures  # matplotlib only once the run file has loaded

    figures = write_run_figures(run_result, args.output, shapes=args.shapes, file_arrays=file_arrays)
    line = f"wrote {len(figures)} figures to {args.output}: {', '.join(figures)}"
    missing = missing_figures(run_result)
    if missing:
        line += f' (saved with save = "{run_result.save_mode}": ' + "; ".join(f"{k} {why}" for k, why in missing.items()) + ")"
    print(line)
    return 0
