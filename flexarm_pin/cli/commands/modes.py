"""``flexarm modes``: arm TOML -> natural frequencies and damping ratios as JSON on stdout."""

from __future__ import annotations

import json
from pathlib import Path

from flexarm_pin.cli.commands.common import add_motor_angles_option, load_arm_noting, parse_numbers
from flexarm_pin.errors import ConfigError

HELP = "natural frequencies and damping ratios of the arm linearized about the straight configuration (or its equilibrium)"
DEFAULT_COUNT = 5
SHAPES_FILE = "mode_shapes.png"
MOTORS = ("locked", "free")  # as in flexarm_pin.model.modes, which imports Pinocchio; a test checks that they agree


def configure(p) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT, help=f"number of modes (default {DEFAULT_COUNT})")
    p.add_argument("--motors", choices=MOTORS, default="locked", help="motor joints held (default) or free")
    p.add_argument("--plot", type=Path, metavar="DIR", help=f"also draw the mode shapes into DIR/{SHAPES_FILE}")
    add_motor_angles_option(
        p, help="motor angles, rad, space- or comma-separated: the configuration, links straight (default: all 0)"
    )
    p.add_argument(
        "--equilibrium", action="store_true",
        help="linearize about the static equilibrium under gravity found from there (locked motors held at those angles)",
    )  # fmt: skip


def run(args) -> int:
    from flexarm_pin.design.linear import motor_configuration
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.modes import damping_ratios, natural_modes
    from flexarm_pin.model.statics import configuration_record, static_equilibrium

    if args.plot is not None and args.plot.exists() and not args.plot.is_dir():
        raise ConfigError(f"--plot {args.plot} exists and is not a directory")
    arm = ArmModel.from_params(load_arm_noting(args.arm))
    q = None if args.motor_angles is None else motor_configuration(arm, parse_numbers("--motor-angles", args.motor_angles))
    if args.equilibrium:
        q = static_equilibrium(arm, motors=args.motors, q0=q).q
    modes = natural_modes(arm, count=args.count, motors=args.motors, q=q)
    held = range(1, arm.n_motors + 1) if args.motors == "locked" else ()
    configuration = configuration_record(arm, arm.neutral() if q is None else q, equilibrium=args.equilibrium, held_motors=held)
    zeta = damping_ratios(arm, modes)
    if args.plot is not None:
        from flexarm_pin.report.runs import plot_mode_shapes, save_figure

        save_figure(plot_mode_shapes(arm, modes, zeta), args.plot / SHAPES_FILE)
    print(
        json.dumps(
            {
                "frequencies_hz": modes.frequencies_hz.tolist(),
                "damping_ratios": zeta.tolist(),
                "motors": args.motors,
                "configuration": configuration,
            }
        )
    )
    return 0
