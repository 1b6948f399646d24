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

from rigs.hard_rig_fit import figures, report, write_config  # noqa: E402

CACHED = ROOT / "tests" / "data" / "hard_rig"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--record", type=Path, default=CACHED, help="folder with record.csv and truth.json")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-iterations", type=int, default=40)
    args = ap.parse_args()
    truth = json.loads((args.record / "truth.json").read_text())
    print(f"load average before: {os.getloadavg()[0]:.1f} (2 cores)")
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
