"""``flexarm modes``: arm TOML -> natural frequencies as JSON on stdout."""

from __future__ import annotations

import json

from ..config import load_arm
from ..model import ArmModel
from ..modes import MOTORS, natural_modes

HELP = "natural frequencies of the arm linearized about the straight configuration"
DEFAULT_COUNT = 5


def configure(p) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument("--count", type=int, default=DEFAULT_COUNT, help=f"number of modes (default {DEFAULT_COUNT})")
    p.add_argument("--motors", choices=MOTORS, default="locked", help="motor joints held (default) or free")


def run(args) -> int:
    modes = natural_modes(ArmModel.from_params(load_arm(args.arm)), count=args.count, motors=args.motors)
    print(json.dumps({"frequencies_hz": modes.frequencies_hz.tolist(), "motors": args.motors}))
    return 0
