"""``flexarm modes``: arm TOML -> natural frequencies and damping ratios as JSON on stdout."""

from __future__ import annotations

import json
from pathlib import Path

from .common import load_arm_noting

HELP = "natural frequencies and damping ratios of the arm linearized about the straight configuration (or its equilibrium)"
DEFAULT_COUNT = 5
SHAPES_FILE = "mode_shapes.png"
MOTORS = ("locked", "free")  # as in flexarm_pin.modes, which imports Pinocchio; a test checks that they agree


def configure(p) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT, help=f"number of modes (default {DEFAULT_COUNT})")
    p.add_argument("--motors", choices=MOTORS, default="locked", help="motor joints held (default) or free")
    p.add_argument("--plot", type=Path, metavar="DIR", help=f"also draw the mode shapes into DIR/{SHAPES_FILE}")
    p.add_argument(
        "--equilibrium", action="store_true", help="linearize about the static equilibrium under gravity (from straight)"
    )


def run(args) -> int:
    from ..model import ArmModel
    from ..modes import damping_ratios, natural_modes
    from ..statics import static_equilibrium

    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        raise ValueError(f"--plot {args.plot} exists and is not a directory")
    arm = ArmModel.from_params(load_arm_noting(args.arm))
    q = static_equilibrium(arm, motors=args.motors).q if args.equilibrium else None
    modes = natural_modes(arm, count=args.count, motors=args.motors, q=q)
    zeta = damping_ratios(arm, modes)
    if args.plot is not None:
        from ..report.runs import plot_mode_shapes, save_figure

        save_figure(plot_mode_shapes(arm, modes, zeta), args.plot / SHAPES_FILE)
    print(json.dumps({"frequencies_hz": modes.frequencies_hz.tolist(), "damping_ratios": zeta.tolist(), "motors": args.motors}))
    return 0
