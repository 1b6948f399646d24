"""The hard rig fitted by the package: every parameter's error in standard errors, the validation half's RMS.

The record comes from tests/rigs/hard_rig.py, a generator that shares no code with the package
(its own Lagrange equations, scipy Radau): two flexible links of 8 rods, a 2 kg body with inertia
on link 1's end, compliant drives at both motors, a 0.4 degree base tilt, 60 s of closed-loop PD
motion, root moments behind a 2 Hz second-order analogue low-pass with AR(1) noise (phi 0.9).
The package fits the first half (tests/rigs/hard_rig_fit.py: nine parameters, the filter
modelled, the noise level given) and predicts the second.  Prints each parameter's error in its
white standard errors (the package's, s^2 (J^T J)^-1) and in HAC (Newey-West, 100 lags) standard
errors, the residuals' lag-1 autocorrelation, and the RMS error over the noise level on both halves.
What it is measured against: every parameter within 3 robust standard errors, the validation
RMS within 20 % of the noise level.

    python benchmarks/identify_hard_rig.py [--record DIR] [--workers 2]
    python benchmarks/identify_hard_rig.py --structure without-drive-compliance [--starts 3] [--seed 1]

``--structure without-drive-compliance``: the same record fitted with the wrong structure, the drives
taken rigid (no drive_stiffness or drive_damping on either link, seven parameters), from the same starts
and with ``[fit] starts = N`` (seeded), through ``flexarm identify``'s library call; then the right
structure the same way (one start, 40 iterations at most; ``--max-iterations`` caps each of the wrong
structure's starts).  Prints what fit.json and the report say of each: how the fit
stopped, the residual variance and each signal's lag-1 autocorrelation and variance in noise units,
the whiteness warning, the RMS error over the noise level on both halves, the multi-start's distinct
minima.  Each fit's outputs are kept in benchmarks/.cache/hard_rig_<structure>/ and reused by a later
run (``--refit`` fits again).
``--record DIR`` takes DIR/record.csv and DIR/truth.json (written by ``python tests/rigs/hard_rig.py -o DIR``);
without it the cached record tests/data/hard_rig/ is used.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from rigs.hard_rig_fit import (  # noqa: E402
    STRUCTURES,
    figures,
    identify_summary,
    report,
    structure_figures,
    structure_report,
    write_config,
)

CACHED = ROOT / "tests" / "data" / "hard_rig"
OUTPUTS = ROOT / "benchmarks" / ".cache"
RIGHT_ITERATIONS = 40  # the right structure's fit beside the wrong one: as in the default mode


def structures(args: argparse.Namespace, truth: dict) -> None:
    """The wrong structure's fit beside the right one's, both through flexarm identify (module docstring)."""
    figs = {}
    for structure in (args.structure, "right"):
        out = OUTPUTS / f"hard_rig_{structure}"
        starts, iterations = (args.starts, args.max_iterations) if structure != "right" else (1, RIGHT_ITERATIONS)
        if args.refit or not (out / "fit.json").exists():
            config = write_config(
                out / "config", truth, args.record / "record.csv", max_iterations=iterations,
                workers=args.workers, structure=structure, starts=starts, seed=args.seed,
            )  # fmt: skip
            t0 = time.perf_counter()
            identify_summary(config, out, progress=lambda line: print(line, file=sys.stderr, flush=True))
            print(f"{structure}: fitted in {time.perf_counter() - t0:.0f} s wall (load average {os.getloadavg()[0]:.1f})")
        else:
            print(f"{structure}: read from {out / 'fit.json'} (--refit to fit again)")
        figs[structure] = structure_figures(json.loads((out / "fit.json").read_text()), truth)
        print(structure_report(structure, figs[structure]), flush=True)
    wrong, right = figs[args.structure], figs["right"]
    variances = f"{args.structure} {wrong['residual_variance']:.4g}, right {right['residual_variance']:.4g}"
    print(f"residual variance in noise units: {variances}")
    for name in right["validation_rms_over_noise"]:
        print(
            f"{name} validation RMS / noise: {args.structure} {wrong['validation_rms_over_noise'][name]:.3f}, "
            f"right {right['validation_rms_over_noise'][name]:.3f}"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", type=Path, default=CACHED, help="folder with record.csv and truth.json")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-iterations", type=int, default=40)
    ap.add_argument("--structure", choices=STRUCTURES[1:], help="fit this wrong structure beside the right one")
    ap.add_argument("--starts", type=int, default=3, help="[fit] starts of the wrong structure's fit")
    ap.add_argument("--seed", type=int, default=1, help="[fit] seed of its Latin hypercube")
    ap.add_argument("--refit", action="store_true", help="fit again, not reading benchmarks/.cache")
    args = ap.parse_args()
    truth = json.loads((args.record / "truth.json").read_text())
    print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores)")
    if args.structure:
        structures(args, truth)
        return
    with tempfile.TemporaryDirectory() as tmp:
        config = write_config(
            Path(tmp), truth, args.record / "record.csv", max_iterations=args.max_iterations, workers=args.workers
        )
        t0 = time.perf_counter()
        fig = figures(config, truth)
        wall = time.perf_counter() - t0
    print(report(fig))
    worst_hac = max(abs(r["error_over_hac_se"]) for r in fig["parameters"])
    worst_white = max(abs(r["error_over_white_se"]) for r in fig["parameters"])
    validation = fig["validation_rms_over_noise"]
    print(f"largest |error| / white SE: {worst_white:.2f}; / HAC SE: {worst_hac:.2f} (aim: within 3 robust SEs)")
    print("validation RMS / noise - 1: " + ", ".join(f"{k} {v - 1:+.3f}" for k, v in validation.items()) + " (aim: within 0.2)")
    print(f"wall, fit and figures: {wall:.0f} s; load average after: {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
