"""Reduced models of the paper's arm against the full linear model: frequency-response errors.

Prints, per reduced order, the largest relative error of the frequency response
(max singular value of G - G_r over that of G, outputs motor angles, root moments and tip
position, inputs the motor torques) on a log grid from 0.1 f_1 to the highest mode kept, and
up to 100 Hz; modal truncation always, balanced truncation when python-control and slycot
are installed (``pip install ".[balanced]"``).

    python scripts/reduced_models.py [--segments 99] [--modes 2,4,8,16] [--no-balanced]
"""

from __future__ import annotations

import argparse

import numpy as np

from flexarm_pin.config.files import with_segments
from flexarm_pin.design.linear import linearize
from flexarm_pin.design.reduce import balanced_truncation, frequency_response_error, modal_truncation
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams

OUTPUTS = ("motor_angles", "root_moments", "tip_position")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=99)
    p.add_argument("--modes", default="2,4,8,16")
    p.add_argument("--no-balanced", action="store_true")
    args = p.parse_args()
    arm = ArmModel.from_params(with_segments(ArmParams(), segments=[args.segments]))
    full = linearize(arm, outputs=OUTPUTS)
    f_full, _ = full.oscillatory_modes()
    print(f"2 x {args.segments} rods, {full.n_states} states, motors free; first flexible mode {f_full[0]:.3f} Hz")
    print("flexible modes | states | highest kept Hz | modal: error to it, to 100 Hz | balanced: error to it, to 100 Hz")
    for k in (int(x) for x in args.modes.split(",")):
        modal = modal_truncation(full, flexible_modes=k)
        f_top = f_full[k - 1]
        band = 2 * np.pi * np.geomspace(0.1 * f_full[0], f_top, 300)
        wide = 2 * np.pi * np.geomspace(0.1 * f_full[0], 100.0, 400)
        line = f"{k:14d} | {modal.n_states:6d} | {f_top:15.2f} | "
        line += (
            f"{frequency_response_error(full, modal, band).max():8.3g}, {frequency_response_error(full, modal, wide).max():8.3g}"
        )
        if not args.no_balanced:
            try:
                balanced = balanced_truncation(full, order=modal.n_states)
            except ImportError as e:
                print(line + f" | {e}")
                continue
            bal_band = frequency_response_error(full, balanced, band).max()
            line += f" | {bal_band:8.3g}, {frequency_response_error(full, balanced, wide).max():8.3g}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
