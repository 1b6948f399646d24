"""What ``flexarm`` imports before it starts: building the parser imports every command module,
so their top level stays light, and the commands that compute nothing heavy never import it.

Each case runs the command in a fresh interpreter and reads that interpreter's own
``sys.modules`` at exit.  The command modules repeat a few of the library's constants as
plain tuples (the choices and defaults their options show); the last tests check that they
agree with the library and that the errors known only once a module is imported still map
to exit 2.
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from flexarm_pin.cli import build_parser

# heavy, and used by a few commands only
HEAVY = ("numba", "dask", "distributed", "matplotlib", "meshcat", "scipy.optimize", "control")
# not heavy, but nothing of --version, --help or generate needs them (the URDF is a pure function of the parameters)
UNNEEDED_BY_GENERATE = ("pinocchio", "scipy", "flexarm_pin.simulation.integrate", "flexarm_pin.model.arm")
UNNEEDED_BY_PARSER = ("numpy",)  # --version and --help only read the command modules' top level

CHILD = """
import json, sys
from flexarm_pin.cli import main
try:
    code = main(sys.argv[2:])
except SystemExit as e:
    code = e.code
with open(sys.argv[1], "w") as f:
    json.dump({"code": code, "modules": sorted(sys.modules)}, f)
"""


def modules_after(argv: list[str], tmp_path) -> tuple[int, list[str]]:
    """Exit code of ``flexarm *argv`` in a fresh interpreter, and the modules it had imported at exit."""
    out = tmp_path / "modules.json"
    res = subprocess.run([sys.executable, "-c", CHILD, str(out), *argv], cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    found = json.loads(out.read_text())
    return found["code"], found["modules"]


def imported(modules: list[str], names: tuple[str, ...]) -> list[str]:
    """The names of ``names`` that are imported, as themselves or through a submodule."""
    return [n for n in names if any(m == n or m.startswith(f"{n}.") for m in modules)]


def test_imported_finds_packages_through_their_submodules():
    assert imported(["numpy", "scipy.optimize._minimize", "flexarm_pin.control.controllers"], HEAVY) == ["scipy.optimize"]
    assert imported(["controlled"], HEAVY) == []


@pytest.mark.parametrize("argv", [["--version"], ["--help"]])
def test_version_and_help_import_no_heavy_module(argv, tmp_path):
    code, modules = modules_after(argv, tmp_path)
    assert code == 0
    assert "flexarm_pin.cli.commands.paper" in modules  # every command module was read to build the parser
    assert imported(modules, HEAVY + UNNEEDED_BY_GENERATE + UNNEEDED_BY_PARSER) == []


@pytest.mark.parametrize("arm_file", [False, True])
def test_generate_imports_no_heavy_module(arm_file, tmp_path):
    arm = []
    if arm_file:
        (tmp_path / "arm.toml").write_text("[[links]]\nsegments = 5\n[[links]]\nsegments = 4\n")
        arm = ["arm.toml"]
    code, modules = modules_after(["generate", *arm, "-o", "arm.urdf"], tmp_path)
    assert code == 0
    assert "<robot" in (tmp_path / "arm.urdf").read_text()
    assert "flexarm_pin.model.urdf" in modules
    assert imported(modules, HEAVY + UNNEEDED_BY_GENERATE) == []


def test_a_command_that_uses_a_heavy_module_still_imports_it(tmp_path):
    # the module lists above are real: a command that builds a Pinocchio model shows it among them
    code, modules = modules_after(["linearize", "-o", "model.npz", "--outputs", "motor_angles"], tmp_path)
    assert code == 0 and (tmp_path / "model.npz").exists()
    assert "pinocchio" in modules


def _option(command: str, dest: str):
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    return next(a for a in sub.choices[command]._actions if a.dest == dest)


def test_the_commands_constants_agree_with_the_library():
    from flexarm_pin import validation
    from flexarm_pin.design import linear as linearize
    from flexarm_pin.model import modes
    from flexarm_pin.preshape import optimize, shaping
    from flexarm_pin.studies import paper

    assert tuple(_option("paper", "case").choices) == paper.CASES
    assert tuple(_option("paper", "optimizer").choices) == optimize.METHODS
    assert tuple(_option("paper", "basis").choices) == shaping.BASES
    assert tuple(_option("modes", "motors").choices) == modes.MOTORS
    outputs = _option("linearize", "outputs")
    assert outputs.default == ",".join(linearize.DEFAULT_OUTPUTS) and ", ".join(linearize.OUTPUTS) in outputs.help
    assert _option("validate", "segments").default == ",".join(map(str, validation.DEFAULT_SEGMENTS))
    assert _option("validate", "reference_segments").default == validation.DEFAULT_REFERENCE_SEGMENTS


def test_a_diverging_run_fails_with_one_line_and_saves_its_finite_samples(tmp_path):
    # SimulationDiverged is caught only once the integrator is imported: simulate imports it, saves the
    # samples computed (the one partial output, said so) and exits 1, a numerical failure
    from flexarm_pin.control.controllers import TorqueTable

    t = np.linspace(0.0, 0.2, 3)
    TorqueTable(t, np.column_stack([np.full(3, 1e12), np.zeros(3)])).to_csv(tmp_path / "tau.csv")
    (tmp_path / "sc.toml").write_text(
        "[arm]\nlinks = [{ segments = 3 }, { segments = 3 }]\n[simulation]\nduration = 0.2\ntol = 0\ndt = 0.001\n"
        '[input]\ntorque_table = "tau.csv"\n'
    )
    res = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "simulate", "sc.toml", "-o", "run.npz", "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 1, res.stderr
    (line,) = res.stderr.strip().splitlines()
    assert line.startswith("flexarm simulate: simulation diverged at t = ") and "saved the" in line
    assert res.stdout.startswith("wrote run.npz (partial: diverged at t = ")
    with np.load(tmp_path / "run.npz") as run:
        assert '"status": "diverged"' in str(run["meta"]) and np.all(np.isfinite(run["q"]))
