"""The package as it was at an earlier commit, for byte-for-byte checks that a change left old inputs alone."""

from __future__ import annotations

import shutil
import subprocess
import sys
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def unpack_commit(commit: str, out: Path, what: str) -> Path:
    """``flexarm_pin`` and ``urdf_templates`` at ``commit``, unpacked into ``out``; a skip naming ``what``
    (the feature the commit came before) outside a git checkout that has it."""
    if shutil.which("git") is None or not (ROOT / ".git").exists():
        pytest.skip("needs the git history of a source checkout")
    known = subprocess.run(["git", "-C", str(ROOT), "cat-file", "-e", f"{commit}^{{commit}}"], check=False)
    if known.returncode != 0:
        pytest.skip(f"the commit before {what} is not in this checkout's history")
    archive = out / "old.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), commit, "flexarm_pin", "urdf_templates"], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(out, filter="data")
    return out


def former_urdf(package: Path, arm_file: Path) -> str:
    """The URDF the unpacked ``package`` (the flat layout) writes for ``arm_file``."""
    script = (
        "import sys; from flexarm_pin.config import load_arm; from flexarm_pin.urdf import arm_to_urdf; "
        "sys.stdout.write(arm_to_urdf(load_arm(sys.argv[1])))"
    )
    run = subprocess.run(
        [sys.executable, "-c", script, str(arm_file)],
        cwd=package,
        env={"PYTHONPATH": str(package), "PATH": ""},
        capture_output=True,
        text=True,
        check=True,
    )
    return run.stdout
