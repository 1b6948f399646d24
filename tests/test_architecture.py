"""The layout: layers point down (no library module imports the command layer), and the module
map of docs/architecture.md names every module of the package."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flexarm_pin"
COMMAND_LAYER = ("flexarm_pin.cli.commands", "flexarm_pin.cli")


def _imports(path: Path) -> set[str]:
    """Absolute names of the flexarm_pin modules that ``path`` imports (at any depth of the file)."""
    package = list(path.relative_to(ROOT).with_suffix("").parts)[:-1]  # a module's package, or the package itself
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
                out.add(prefix)
                out.update(f"{prefix}.{a.name}" for a in node.names)
            elif node.module:
                out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return {name for name in out if name.startswith("flexarm_pin")}


def _library_files() -> list[Path]:
    return [p for p in PACKAGE.rglob("*.py") if "cli" not in p.relative_to(PACKAGE).parts]


def test_imports_see_relative_imports():
    found = _imports(PACKAGE / "cli" / "commands" / "simulate.py")
    assert "flexarm_pin.config.scenario" in found and "flexarm_pin.config.files" in found


def test_no_library_module_imports_the_command_layer():
    offenders = {
        str(p.relative_to(ROOT)): sorted(n for n in _imports(p) if n.startswith(COMMAND_LAYER)) for p in _library_files()
    }
    assert not {k: v for k, v in offenders.items() if v}


def test_the_module_map_names_every_module():
    text = (ROOT / "docs" / "architecture.md").read_text()
    missing = []
    for p in PACKAGE.iterdir():
        if p.suffix == ".py" and "the old path goes in the next release" in p.read_text():
            continue  # a deprecated re-export at a former module path
        if (
            p.is_dir()
            and (p / "__init__.py").exists()
            and "the old path goes in the next release" in (p / "__init__.py").read_text()
            and not list(p.glob("[!_]*.py"))
        ):
            continue
        if p.suffix == ".py" and p.name != "__init__.py" and f"`{p.name}`" not in text and p.name not in text:
            missing.append(p.name)
        if p.is_dir() and (p / "__init__.py").exists() and f"`{p.name}/`" not in text:
            missing.append(f"{p.name}/")
            continue
        if p.is_dir() and (p / "__init__.py").exists() and p.name != "commands":
            missing += [
                f"{p.name}/{m.stem}"
                for m in p.glob("*.py")
                if m.stem not in ("__init__", "__main__") and f"`{m.stem}`" not in text
            ]
    assert not missing, f"docs/architecture.md does not name {missing}"
