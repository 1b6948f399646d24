"""``flexarm generate``: arm TOML -> URDF file."""

from __future__ import annotations

HELP = "write the URDF of an arm (the paper's two-link arm by default)"


def parse_segments(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",")]
    except ValueError as e:
        raise ValueError(f"--segments must be an integer or a comma-separated list of integers, got {text!r}") from e
    for n in values:
        if n < 1:
            raise ValueError(f"--segments must be at least 1, got {n}")
    return values


def configure(p) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument("--links", type=int, help="number of links (repeats the last link)")
    p.add_argument("--segments", help="rods per link: one value, or n1,n2,... per link")
    p.add_argument("-o", "--output", required=True, help="URDF file to write")


def run(args) -> int:
    from ..config import load_arm, with_segments
    from ..fileio import write_text_atomic
    from ..urdf import arm_to_urdf

    arm = load_arm(args.arm)
    segments = None if args.segments is None else parse_segments(args.segments)
    if args.links is not None and args.links < 1:
        raise ValueError(f"--links must be at least 1, got {args.links}")
    arm = with_segments(arm, links=args.links, segments=segments)
    write_text_atomic(args.output, arm_to_urdf(arm))
    return 0
