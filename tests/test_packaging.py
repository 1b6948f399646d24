"""The wheel ships the URDF templates (a top-level folder, which setuptools would leave out)."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.slow
def test_wheel_ships_templates_and_generates_outside_the_checkout(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(ROOT)],
        check=True,
        capture_output=True,
    )
    (wheel,) = wheels.glob("flexarm_pin-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    templates = sorted(n for n in names if n.startswith("flexarm_pin/urdf_templates/") and n.endswith(".xml"))
    assert templates == sorted(f"flexarm_pin/urdf_templates/{p.name}" for p in (ROOT / "urdf_templates").glob("*.xml"))
    modules = {p.relative_to(ROOT).as_posix() for p in (ROOT / "flexarm_pin").rglob("*.py")}
    assert modules <= set(names), sorted(modules - set(names))  # every subpackage (commands/) too
    target = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    code = (
        "import flexarm_pin, flexarm_pin.model.urdf as u, flexarm_pin.model.params as p; "
        f"assert flexarm_pin.__file__.startswith({str(target)!r}), flexarm_pin.__file__; "
        "import flexarm_pin.cli as c; c.build_parser(); "
        "print(len(u.arm_to_urdf(p.paper_arm(segments=3))))"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True, capture_output=True, text=True)
    assert int(out.stdout) > 1000


def test_installed_templates_are_found():
    from importlib import resources

    from flexarm_pin.core.templates import template_dir

    files = {p.name for p in template_dir().iterdir() if p.name.endswith(".xml")}
    assert files == {p.name for p in (ROOT / "urdf_templates").glob("*.xml")}
    try:
        resources.files("flexarm_pin.urdf_templates")
    except ModuleNotFoundError:
        pytest.skip("flexarm_pin imported from the source tree, not installed")


def test_every_subpackage_is_listed_for_the_wheel():
    """pyproject.toml lists the packages by hand: a subpackage missing there is missing from the wheel."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {
        "flexarm_pin." + p.parent.relative_to(ROOT / "flexarm_pin").as_posix().replace("/", ".")
        for p in (ROOT / "flexarm_pin").rglob("__init__.py")
        if p.parent != ROOT / "flexarm_pin"
    }
    assert found | {"flexarm_pin", "flexarm_pin.urdf_templates"} == listed
