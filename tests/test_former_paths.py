"""The former flat module paths: each still imports, warns that the old path goes in the next release,
and gives the same objects as the new path; the package's own code, tests, benchmarks, scripts and
examples import none of them."""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "flexarm_pin"

MOVED = {  # former module (under flexarm_pin) -> where it lives now
    "fileio": "core.fileio",
    "provenance": "core.provenance",
    "params": "model.params",
    "urdf": "model.urdf",
    "model": "model.arm",
    "torques": "model.torques",
    "dynamics": "model.dynamics",
    "statics": "model.statics",
    "modes": "model.modes",
    "instruments": "model.instruments",
    "sensors": "model.sensors",
    "sensor_kernels": "model.sensor_kernels",
    "stepping": "simulation.stepping",
    "stepper_kernels": "simulation.stepper_kernels",
    "integrate": "simulation.integrate",
    "prescribed": "simulation.prescribed",
    "reference": "simulation.reference",
    "results": "simulation.results",
    "sensitivity": "simulation.sensitivity",
    "control": "control.controllers",
    "rigid": "control.rigid",
    "trajectories": "control.trajectories",
    "user_code": "control.user_code",
    "linearize": "design.linear",
    "reduce": "design.reduce",
    "lqg": "design.lqg",
    "shapers": "design.shapers",
    "config": "config.files",
    "scenario": "config.scenario",
    "run_inputs": "config.run_inputs",
    "shaping": "preshape.shaping",
    "optimize": "preshape.optimize",
    "gauss_newton": "preshape.gauss_newton",
    "paper": "studies.paper",
    "shaped_pd": "studies.shaped_pd",
    "lqg_study": "studies.lqg_study",
    "rest_to_rest": "studies.rest_to_rest",
    "sweep": "studies.sweep",
    "identify": "identify.fitting",
    "identify_config": "identify.config",
    "identify_outputs": "identify.outputs",
    "identify_prefit": "identify.prefit",
    "identify_statistics": "identify.statistics",
    "identify_synthetic": "identify.synthetic",
    "records": "identify.records",
    "sensor_model": "identify.sensor_model",
    "beam_theory": "validation.beam_theory",
    "replay": "report.replay",
    "export": "report.export",
}
NOW_A_PACKAGE = ("model", "control", "config", "identify")  # the former module's names are read from the package


def _defined(path: Path) -> set[str]:
    """The names a module defines at its top level (functions, classes, assignments)."""
    names = set()
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.FunctionDef | ast.ClassDef):
            names.add(node.name)
        elif isinstance(node, ast.Assign):
            names.update(n.id for t in node.targets for n in ast.walk(t) if isinstance(n, ast.Name))
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    return names


def _reexported(old: str) -> list[str]:
    """The names the former path gives: its re-export's ``__all__``, or the ``_MOVED`` keys of a package."""
    path = PACKAGE / old / "__init__.py" if (PACKAGE / old).is_dir() else PACKAGE / f"{old}.py"
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id in ("__all__", "_MOVED") for t in node.targets):
            value = node.value
            keys = value.keys if isinstance(value, ast.Dict) else value.elts  # type: ignore[attr-defined]
            return [k.value for k in keys]
    raise AssertionError(f"{path} re-exports nothing")


def _homes(old: str) -> dict[str, str]:
    """Each name of a former path -> the module it is read from (the re-export's import, or ``_MOVED``'s value),
    checked to be a module that defines it."""
    if old == "sweep":
        return dict.fromkeys(_reexported(old), "flexarm_pin.studies.sweep")
    path = PACKAGE / old / "__init__.py" if (PACKAGE / old).is_dir() else PACKAGE / f"{old}.py"
    out = {}
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("flexarm_pin."):
            out.update({a.name: node.module for a in node.names})
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Dict):
            out.update({k.value: v.value for k, v in zip(node.value.keys, node.value.values, strict=True)})  # type: ignore[union-attr]
    assert sorted(out) == sorted(_reexported(old)), old
    for name, module in out.items():
        assert name in _defined(PACKAGE.parent / (module.replace(".", "/") + ".py")), (old, name, module)
    return out


DEPRECATED = "the old path goes in the next release"


_CHILD = """
import importlib, json, sys, warnings
moved, now_a_package, names = json.loads(sys.argv[1])
out = {}
for old, new in moved.items():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if old in now_a_package:
            package = importlib.import_module("flexarm_pin." + old)
            values = {n: getattr(package, n) for n in names[old]}
        else:
            values = vars(importlib.import_module("flexarm_pin." + old))
    out[old] = {
        "warnings": [f"{w.category.__name__}: {w.message}" for w in caught],
        "different": [n for n, home in names[old].items() if values.get(n) is not getattr(importlib.import_module(home), n)],
    }
with warnings.catch_warnings(record=True) as caught:  # the new modules of a former module's name: no warning
    warnings.simplefilter("always")
    from flexarm_pin.model import arm  # noqa: F401
    from flexarm_pin.identify import fitting  # noqa: F401
out["submodule warnings"] = [str(w.message) for w in caught]
import flexarm_pin as fa
from flexarm_pin.design.linear import linearize
out["fa.linearize callable as the function"] = fa.linearize.__call__ is not None and callable(fa.linearize)
out["fa.linearize"] = fa.linearize is linearize or fa.linearize.__call__.__func__.__qualname__
print(json.dumps(out))
"""


def test_each_former_path_warns_and_gives_the_new_objects():
    names = {old: _homes(old) for old in MOVED}
    assert all(names.values())
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, json.dumps([MOVED, NOW_A_PACKAGE, names])],
        capture_output=True, text=True, check=True, cwd=ROOT,
    )  # fmt: skip
    out = json.loads(proc.stdout)
    for old, new in MOVED.items():
        expected = f"DeprecationWarning: flexarm_pin.{old} moved to flexarm_pin.{new}; the old path goes in the next release"
        assert expected in out[old]["warnings"], (old, out[old]["warnings"])
        assert not out[old]["different"], (old, out[old]["different"])
    assert out["submodule warnings"] == []
    assert out["fa.linearize callable as the function"]


def test_a_warning_is_raised_once_per_name_read_from_a_former_module_now_a_package():
    code = (
        "import warnings; warnings.simplefilter('error');"
        "from flexarm_pin.model.arm import ArmModel;"
        "from flexarm_pin.model import ArmModel as old"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert proc.returncode == 1
    assert "DeprecationWarning: flexarm_pin.model moved to flexarm_pin.model.arm" in proc.stderr.splitlines()[-1]


def _former_imports(path: Path) -> list[str]:
    """The former module paths that a file imports (absolute imports; the package uses no relative ones)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        modules = []
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("flexarm_pin"):
            modules = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            modules = [a.name for a in node.names]
        for m in modules:
            parts = m.split(".")
            if len(parts) >= 2 and parts[0] == "flexarm_pin" and parts[1] in MOVED:
                if parts[1] in NOW_A_PACKAGE and (len(parts) == 2 or (PACKAGE / parts[1] / f"{parts[2]}.py").exists()):
                    continue  # the package itself, or one of its modules
                found.append(m)
    return found


def test_nothing_of_the_project_imports_a_former_path():
    offenders = {}
    for folder in ("flexarm_pin", "tests", "benchmarks", "scripts", "examples"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if "the old path goes in the next release" in path.read_text():
                continue  # the re-exports themselves, and this test
            if found := _former_imports(path):
                offenders[str(path.relative_to(ROOT))] = found
    assert not offenders


def test_former_imports_finds_a_former_path(tmp_path):
    # the check above can fail: it sees a former path in a function-level import
    f = tmp_path / "x.py"
    f.write_text("def f():\n    from flexarm_pin.integrate import simulate\n    from flexarm_pin.model import ArmModel\n")
    assert _former_imports(f) == ["flexarm_pin.integrate", "flexarm_pin.integrate.simulate", "flexarm_pin.model.ArmModel"]
