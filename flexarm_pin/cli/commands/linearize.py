"""``flexarm linearize``: arm or scenario TOML (or URDF) -> linear state-space model file (.npz or .mat)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from flexarm_pin.cli.commands.common import add_motor_angles_option, add_note, load_arm_noting, parse_numbers
from flexarm_pin.errors import ConfigError

if TYPE_CHECKING:
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.torques import Disturbances

HELP = "linear state-space model (A, B, C, D) of the arm about a static equilibrium"
# as in flexarm_pin.design.linear, which imports Pinocchio; a test checks that they agree
OUTPUTS = ("motor_angles", "motor_rates", "root_moments", "end_positions", "tip_position", "deflections", "drive_deflections")
DEFAULT_OUTPUTS = ("motor_angles", "tip_position")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("arm", nargs="?", metavar="ARM_OR_SCENARIO", help="arm TOML, scenario TOML or URDF (default: the paper's arm)")
    p.add_argument("-o", "--output", required=True, type=Path, help="model file to write: .npz or .mat (MATLAB)")
    p.add_argument(
        "--outputs", default=",".join(DEFAULT_OUTPUTS),
        help=f"comma-separated output groups from {', '.join(OUTPUTS)} (default {','.join(DEFAULT_OUTPUTS)})",
    )  # fmt: skip
    add_motor_angles_option(
        p, help="motor angles, rad, space- or comma-separated: linearize there, links straight (default: all 0)"
    )
    p.add_argument(
        "--equilibrium", action="store_true",
        help="linearize about the static equilibrium under gravity found from there, the motors held at those angles",
    )  # fmt: skip
    p.add_argument(
        "--disturbances", action="store_true",
        help="include the scenario's friction (sticking, linearized at rest) and cogging (default: left out)",
    )  # fmt: skip


def load_plant(path: str | None) -> tuple[ArmModel, Disturbances]:
    """The arm and disturbances of an arm TOML, a scenario TOML or a URDF file (the paper's arm if None)."""
    from flexarm_pin.config.files import is_arm_file, read_scenario
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.torques import Disturbances

    if path is None:
        return ArmModel.from_params(load_arm_noting(None)), Disturbances()
    if Path(path).suffix == ".urdf":
        return ArmModel.from_file(path), Disturbances()
    if is_arm_file(read_scenario(path)):
        return ArmModel.from_params(load_arm_noting(path)), Disturbances()  # as flexarm modes and generate read it
    from flexarm_pin.config.files import load_scenario
    from flexarm_pin.config.scenario import scenario_arm  # the integrator (numba) only for a scenario file

    scenario = load_scenario(path)
    add_note(scenario.arm_note)
    return scenario_arm(scenario), scenario.disturbances


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from flexarm_pin.design.linear import linearize, motor_configuration
    from flexarm_pin.model.statics import static_equilibrium
    from flexarm_pin.model.torques import Disturbances

    if args.output.suffix not in (".npz", ".mat"):
        raise ConfigError(f"output must end in .npz or .mat, got {args.output.name!r}")
    outputs = [s.strip() for s in args.outputs.split(",") if s.strip()]
    arm, disturbances = load_plant(args.arm)
    q = None if args.motor_angles is None else motor_configuration(arm, parse_numbers("--motor-angles", args.motor_angles))
    if args.equilibrium:
        q = static_equilibrium(arm, motors="locked", q0=q).q
    model = linearize(arm, q=q, disturbances=disturbances if args.disturbances else Disturbances(), outputs=outputs)
    if args.equilibrium:
        model = replace(model, configuration={**model.configuration, "equilibrium": True})
    model.save(args.output)
    print(f"{model.n_states} states, {len(model.input_names)} inputs, {len(model.output_names)} outputs; wrote {args.output}")
    return 0
