"""Rest-to-rest move of one paper link (with the paper's payload) under PD: unshaped, ZV, ZVD, EI.

Prints the closed-loop design mode, then per move the shaper's delay, the residual tip
vibration (largest deflection after the shaped command ends) and its reduction against
the unshaped move; every move is simulated on the full nonlinear model.

    python scripts/rest_to_rest.py [--segments 99] [--amplitude 0.5] [--move-time 0.2]
"""

from __future__ import annotations

import argparse

from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.studies.rest_to_rest import AMPLITUDE, KD, KP, MOVE_TIME, rest_to_rest_study


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--segments", type=int, default=99)
    p.add_argument("--amplitude", type=float, default=AMPLITUDE, help="rad")
    p.add_argument("--move-time", type=float, default=MOVE_TIME, help="s")
    args = p.parse_args()
    arm = ArmModel.from_params(ArmParams(links=(LinkParams(segments=args.segments),), payload=PayloadParams()))
    (f, zeta), moves = rest_to_rest_study(arm, amplitude=args.amplitude, move_time=args.move_time)
    print(f"one link, {args.segments} rods, paper payload; PD K_P = {KP:g} N m/rad, K_D = {KD:g} N m s/rad")
    print(
        f"move {args.amplitude:g} rad in {args.move_time:g} s (Peisekah); "
        f"design mode (closed loop): {f:.4g} Hz, zeta = {zeta:.4g}"
    )
    print("move      | delay s | residual tip vibration mm | reduction | peak mm")
    base = moves[0].residual_m
    for m in moves:
        print(
            f"{m.shaper:9s} | {m.delay_s:7.4f} | {1e3 * m.residual_m:25.4g} | {base / m.residual_m:8.1f}x | {1e3 * m.peak_m:7.4g}"
        )


if __name__ == "__main__":
    main()
