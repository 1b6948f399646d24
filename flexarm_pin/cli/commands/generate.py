"""``flexarm generate``: arm TOML -> URDF file (or MJCF, for MuJoCo)."""

from __future__ import annotations

from flexarm_pin.cli.commands.common import load_arm_noting
from flexarm_pin.errors import ConfigError

HELP = "write the URDF (or MuJoCo MJCF) of an arm (the paper's two-link arm by default)"
FORMATS = ("urdf", "mjcf")


def parse_segments(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",")]
    except ValueError as e:
        raise ConfigError(f"--segments must be an integer or a comma-separated list of integers, got {text!r}") from e
    for n in values:
        if n < 1:
            raise ConfigError(f"--segments must be at least 1, got {n}")
    return values


def configure(p) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument("--links", type=int, help="number of links (repeats the last link)")
    p.add_argument("--segments", help="rods per link: one value, or n1,n2,... per link")
    p.add_argument("--format", choices=FORMATS, default="urdf", help="urdf (default) or mjcf (MuJoCo's XML)")
    p.add_argument("--timestep", type=float, metavar="DT", help="with --format mjcf: MuJoCo's step, s (default: MuJoCo's)")
    p.add_argument("-o", "--output", required=True, help="file to write (URDF, or MJCF with --format mjcf)")


def closing_line(path, urdf: str, n_links: int, reach: float) -> str:
    """One line on what was written: the file, its links, its revolute joints (motors, pseudo-joints, clamps), the reach."""
    from xml.etree import ElementTree

    joints = sum(j.get("type") == "revolute" for j in ElementTree.fromstring(urdf).iter("joint"))
    return f"wrote {path}: {_count(n_links, 'link')}, {_count(joints, 'revolute joint')}, reach {reach:.6g} m"


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def run(args) -> int:
    from flexarm_pin.config.files import with_segments
    from flexarm_pin.core.fileio import write_text_atomic
    from flexarm_pin.errors import ConfigError

    if args.timestep is not None and args.format != "mjcf":
        raise ConfigError("--timestep applies to --format mjcf only")
    arm = load_arm_noting(args.arm)
    segments = None if args.segments is None else parse_segments(args.segments)
    if args.links is not None and args.links < 1:
        raise ConfigError(f"--links must be at least 1, got {args.links}")
    arm = with_segments(arm, links=args.links, segments=segments)
    if args.format == "mjcf":
        from flexarm_pin.model.chain import arm_chain
        from flexarm_pin.model.mjcf import arm_to_mjcf

        if args.timestep is not None and not args.timestep > 0:  # also NaN
            raise ConfigError(f"--timestep must be positive, got {args.timestep}")
        text = arm_to_mjcf(arm, timestep=args.timestep)
        joints = _count(len(arm_chain(arm).joints), "hinge joint")
        line = f"wrote {args.output}: {_count(arm.n_links, 'link')}, {joints}, reach {arm.reach:.6g} m"
    else:
        from flexarm_pin.model.urdf import arm_to_urdf

        text = arm_to_urdf(arm)
        line = closing_line(args.output, text, arm.n_links, arm.reach)
    write_text_atomic(args.output, text)
    print(line)
    return 0
