"""The README stays a user's page, and the contributor's and performance pages name files that exist.

The README: at most about 150 lines, no measurement log (load averages, per-commit rows), one
link to docs/performance.md. CONTRIBUTING.md and docs/performance.md: every repository path they
name (``flexarm_pin/...``, ``tests/...``, ``benchmarks/...``, ``examples/...``) exists, and every
benchmark script is named on the performance page.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README_MAX_LINES = 150
PATH = re.compile(r"(?<![\w/.])((?:flexarm_pin|tests|benchmarks|examples|docs|scripts|studies)/[\w./-]*\w)")


def named_paths(text: str) -> set[str]:
    """Repository paths named in ``text`` (code spans, links, prose), a trailing ``#anchor`` removed."""
    return {p.split("#", 1)[0].rstrip(".") for p in PATH.findall(text)}


def test_named_paths_are_read_from_text():
    text = "see `flexarm_pin/model/arm.py`, [x](docs/formats.md#runs) and tests/test_cli.py; not a/flexarm_pin/b"
    assert named_paths(text) == {"flexarm_pin/model/arm.py", "docs/formats.md", "tests/test_cli.py"}


def test_the_readme_is_a_users_page():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= README_MAX_LINES
    assert "load average" not in text.lower()
    assert not re.search(r"\(`[0-9a-f]{7}`", text), "a per-commit row"
    assert "docs/performance.md" in text


def test_contributing_and_performance_name_files_that_exist():
    for page in ("CONTRIBUTING.md", "docs/performance.md"):
        text = (ROOT / page).read_text()
        base = (ROOT / page).parent
        missing = [p for p in sorted(named_paths(text)) if not (ROOT / p).exists() and not (base / p).exists()]
        assert not missing, f"{page} names paths that do not exist: {missing}"


def test_every_benchmark_script_is_on_the_performance_page():
    text = (ROOT / "docs" / "performance.md").read_text()
    helpers = {"common.py", "mujoco_model.py"}  # imported by the benchmarks, not run
    for script in sorted((ROOT / "benchmarks").glob("*.py")):
        if script.name not in helpers:
            assert f"benchmarks/{script.name}" in text, script.name
