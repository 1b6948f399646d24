"""``flexarm predict IDENTIFIED_DIR RECORD.csv -o DIR``: a new record simulated with an identified arm and sensors.

Writes DIR/prediction.json (RMS errors relative to each signal's RMS), DIR/predicted.csv and
DIR/prediction_signals.png (``identify.predict``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from flexarm_pin.cli.commands.common import check_output_dir

HELP = "predict a new record with the arm and sensor models that flexarm identify fitted"


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("identified", type=Path, metavar="IDENTIFIED_DIR", help="the output directory of flexarm identify")
    p.add_argument("record", type=Path, metavar="RECORD.csv", help="the measured record to predict")
    p.add_argument("-o", "--output", required=True, type=Path, metavar="DIR", help="directory to write")
    p.add_argument(
        "--inputs", choices=("motor_angles", "torques"), default="motor_angles",
        help="prescribe the record's motor angles (default) or apply its torques",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.identify.predict import predict_to_dir

    check_output_dir(args.output)
    summary = predict_to_dir(args.identified, args.record, args.output, inputs=args.inputs)
    errors = ", ".join(f"{s['signal']} {100 * s['relative_rms_error']:.3g} %" for s in summary["signals"])
    print(f"{summary['record']}: RMS error relative to the signal's RMS: {errors}; wrote {args.output}")
    return 0
