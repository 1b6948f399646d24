"""What made an output: code, library versions, command line, time, integrator settings.

Every file a command writes (run npz ``meta``, ``summary.json``, sweep points, the
validation report) carries ``provenance(...)``, so that a result can be traced to
the code and the settings that produced it and be reproduced.
"""

from __future__ import annotations

import platform
import shlex
import sys
from datetime import UTC, datetime
from functools import cache
from pathlib import Path

from flexarm_pin.core.jsonio import sha256

_COMMAND: list[str] | None = None  # set by the command line (cli.main); sys.argv otherwise


def set_command_line(argv: list[str]) -> None:
    """Record the command line this process runs (``flexarm`` and its arguments)."""
    global _COMMAND
    _COMMAND = list(argv)


def command_line() -> str:
    """The command line of this process, shell-quoted."""
    return shlex.join(sys.argv if _COMMAND is None else _COMMAND)


@cache
def code_fingerprint() -> str:
    """SHA-256 (hex) of the simulation code: every .py file of the package and its URDF templates.

    Files are taken in the order of their relative paths (``flexarm_pin/...``,
    ``urdf_templates/...``), each as its path and contents; computed once per
    process (an edit during a run does not change it).
    """
    from flexarm_pin.core.templates import template_dir

    package = Path(__file__).resolve().parents[1]  # flexarm_pin/, this module being in core/
    files = [(p.relative_to(package.parent).as_posix(), p.read_bytes()) for p in package.rglob("*.py")]
    templates = template_dir()
    files += [
        (f"urdf_templates/{t.name}", t.read_bytes()) for t in templates.iterdir() if t.is_file() and t.name.endswith(".xml")
    ]
    return sha256(*(part for rel, data in sorted(files) for part in (f"{rel}\0{len(data)}\0", data)))


@cache
def versions() -> dict[str, str]:
    """Versions of flexarm_pin, Python, Pinocchio, numpy and scipy."""
    import numpy
    import pinocchio
    import scipy

    from flexarm_pin.core.version import __version__

    return {
        "flexarm_pin": __version__,
        "python": platform.python_version(),
        "pinocchio": pinocchio.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
    }


def provenance(*, integrator: dict | None = None) -> dict:
    """What made an output, as a JSON-ready dict.

    Parameters
    ----------
    integrator : dict, optional
        The resolved integrator settings (``integrate.resolved_stepping``) of the runs
        the output holds.

    Returns
    -------
    dict
        ``versions`` (flexarm_pin, python, pinocchio, numpy, scipy), ``code_fingerprint``,
        ``command_line``, ``created_utc`` (ISO 8601), and ``integrator`` when given.
    """
    out = {
        "versions": versions(),
        "code_fingerprint": code_fingerprint(),
        "command_line": command_line(),
        "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
    }
    if integrator is not None:
        out["integrator"] = dict(integrator)
    return out


def markdown(record: dict) -> list[str]:
    """Lines of a Markdown section listing a ``provenance`` record."""
    lines = ["## Provenance", ""]
    lines += [f"- {name} {version}" for name, version in record["versions"].items()]
    lines += [
        f"- code fingerprint (SHA-256 of the package sources): `{record['code_fingerprint']}`",
        f"- command line: `{record['command_line']}`",
        f"- created (UTC): {record['created_utc']}",
    ]
    if "integrator" in record:
        lines.append("- integrator: " + ", ".join(f"{k} = {v}" for k, v in record["integrator"].items()))
    return [*lines, ""]
