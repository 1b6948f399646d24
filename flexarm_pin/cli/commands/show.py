"""``flexarm show``: arm TOML -> its resolved parameters, those the paper's defaults gave marked, and
what follows from them (rod lengths, total mass, reach, the lowest natural frequencies)."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flexarm_pin.config.files import ArmFile

HELP = "the resolved parameters of an arm, those taken from the paper's defaults marked, and its natural frequencies"
DEFAULT_COUNT = 3
MARK = "(paper default)"
MOTORS = ("locked", "free")  # as in flexarm_pin.model.modes, which imports Pinocchio
# what a line of the table shows: key, label, unit
LINK_ROWS = (
    ("length", "length", "m"),
    ("segments", "segments", ""),
    ("mass", "mass", "kg"),
    ("EI", "EI", "N m^2"),
    ("damping", "damping", "N m s"),
    ("hub_mass", "hub mass", "kg"),
    ("hub_inertia", "hub inertia", "kg m^2"),
)
PAYLOAD_ROWS = (("mass", "mass", "kg"), ("inertia", "inertia", "kg m^2"))


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("arm", nargs="?", help="arm TOML file (default: the paper's arm)")
    p.add_argument(
        "--count", type=int, default=DEFAULT_COUNT,
        help=f"lowest natural frequencies, motors locked and free (default {DEFAULT_COUNT})",
    )  # fmt: skip
    p.add_argument("--json", action="store_true", help="one JSON object on stdout instead of the table")


def defaulted_values(arm_file: ArmFile) -> list[str]:
    """Every value the paper's defaults gave, as ``links[i].key`` and ``payload.key``: ``config.defaulted_keys``
    with a whole absent ``links`` or ``payload`` table spelt out."""
    from flexarm_pin.config.files import RIG_LINK_KEYS, RIG_PAYLOAD_KEYS

    out: list[str] = []
    for key in arm_file.defaulted:
        if key == "links":
            out += [f"links[{i}].{k}" for i in range(1, arm_file.arm.n_links + 1) for k in RIG_LINK_KEYS]
        elif key == "payload":
            out += [f"payload.{k}" for k in RIG_PAYLOAD_KEYS]
        else:
            out.append(key)
    return out


def describe(arm_file: ArmFile, *, count: int) -> dict[str, Any]:
    """The JSON form: resolved parameters (SI units), the defaulted values, the derived quantities."""
    from flexarm_pin.model.arm import ArmModel
    from flexarm_pin.model.modes import natural_modes
    from flexarm_pin.model.statics import static_equilibrium

    arm = arm_file.arm
    model = ArmModel.from_params(arm)
    frequencies = {}
    for motors in MOTORS:
        # under gravity the straight arm is in general no equilibrium: about the static one, as modes --equilibrium
        q = static_equilibrium(model, motors=motors).q if arm.gravity is not None else None
        frequencies[motors] = natural_modes(model, count=count, motors=motors, q=q).frequencies_hz.tolist()
    links = []
    for link in arm.links:
        d: dict[str, Any] = {key: getattr(link, key) for key, _, _ in LINK_ROWS}
        d.update(discretization=link.discretization, rigid=link.rigid, width=link.width, thickness=link.thickness)
        d["damping_ratio"] = link.damping_ratio  # None: the damping was given as a coefficient
        body = link.end_body
        d["end_body"] = None if body is None else {"mass": body.mass, "inertia": body.inertia, "offset": list(body.offset)}
        d["drive"] = None if not link.compliant_drive else {"stiffness": link.drive_stiffness, "damping": link.drive_damping}
        links.append(d)
    payload = arm.payload
    return {
        "file": None if arm_file.path is None else str(arm_file.path),
        "links": links,
        "payload": {"mass": payload.mass, "inertia": payload.inertia, "offset": list(payload.offset)},
        "gravity": None if arm.gravity is None else list(arm.gravity),
        "defaulted": defaulted_values(arm_file),
        "derived": {
            "rod_length_m": [link.rod_length for link in arm.links],
            "total_mass_kg": arm.total_mass,
            "reach_m": arm.reach,
            "about": "straight" if arm.gravity is None else "equilibrium",
            "frequencies_hz": frequencies,
        },
    }


def _row(label: str, value: Any, unit: str, defaulted: bool) -> str:
    text = f"{value:.6g}" if isinstance(value, float) else str(value)
    return f"  {label + ':':<16}{' '.join(s for s in (text, unit, MARK if defaulted else '') if s)}"


def table(d: dict[str, Any]) -> str:
    """The text form of ``describe``'s dict: one line per value, those the paper's defaults gave marked."""
    defaulted = set(d["defaulted"])
    lines = ["arm: " + (d["file"] or "the paper's arm (no file)")]
    for i, link in enumerate(d["links"], start=1):
        lines.append(f"link {i}:")
        for key, label, unit in LINK_ROWS:
            if link["rigid"] and key in ("segments", "EI", "damping"):
                continue
            lines.append(_row(label, link[key], unit, f"links[{i}].{key}" in defaulted))
            if key == "damping" and link.get("damping_ratio") is not None:
                lines.append(_row("damping ratio", link["damping_ratio"], "(first clamped-free mode; gives the damping)", False))
        body = link["end_body"]
        if body is None:
            lines.append(_row("end body", "none", "", False))
        else:
            text = "{:.6g} kg, {:.6g} kg m^2 at ({:.6g}, {:.6g})".format(body["mass"], body["inertia"], *body["offset"])
            lines.append(_row("end body", text, "m", False))
        drive = link.get("drive")
        if drive is not None:
            text = "compliant, {:.6g} N m/rad, {:.6g} N m s/rad".format(drive["stiffness"], drive["damping"])
            lines.append(_row("drive", text, "", False))
        layout = "rigid" if link["rigid"] else f"flexible, {link['discretization']} discretization"
        lines.append(_row("layout", layout, "", False))
    lines.append("payload:")
    for key, label, unit in PAYLOAD_ROWS:
        lines.append(_row(label, d["payload"][key], unit, f"payload.{key}" in defaulted))
    lines.append(_row("offset", "({:.6g}, {:.6g})".format(*d["payload"]["offset"]), "m", False))
    gravity = "none (horizontal plane)" if d["gravity"] is None else "({:.6g}, {:.6g}) m/s^2".format(*d["gravity"])
    lines.append(f"gravity: {gravity}")
    derived = d["derived"]
    lines.append("derived:")
    rods = ", ".join(f"{x:.6g}" for x in derived["rod_length_m"])
    lines.append(_row("rod length", rods, "m", False))
    lines.append(_row("total mass", derived["total_mass_kg"], "kg", False))
    lines.append(_row("reach", derived["reach_m"], "m", False))
    # under gravity: the equilibrium reached from motor angles 0, the locked motors held there, the free ones settled
    about = "straight arm" if derived["about"] == "straight" else "equilibrium reached from motor angles 0"
    for motors in MOTORS:
        hz = ", ".join(f"{f:.4g}" for f in derived["frequencies_hz"][motors])
        lines.append(_row(f"{motors} modes", hz, f"Hz (motors {motors}, about the {about})", False))
    n = len(defaulted)
    lines.append(f"{n} value{'' if n == 1 else 's'} {MARK}" if n else "every rig value given by the file")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from flexarm_pin.config.files import read_arm_file

    d = describe(read_arm_file(args.arm), count=args.count)
    print(json.dumps(d) if args.json else table(d))
    return 0
