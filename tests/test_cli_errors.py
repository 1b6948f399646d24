"""How ``flexarm`` ends on an error (``flexarm_pin.errors``): bad input is one line and exit 2, Ctrl-C exit 130
with what was computed saved, a run that cannot go on exit 1, and any other exception a bug with its traceback."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

from flexarm_pin.errors import (
    ConfigError,
    FitError,
    FlexarmError,
    ModelError,
    SimulationDiverged,
    SimulationError,
    SimulationInterrupted,
    SimulationStalled,
)

SCENARIO = "[arm]\n[[arm.links]]\nsegments = 5\n[[arm.links]]\nsegments = 5\n[simulation]\nduration = 0.2\noutput_dt = 0.01\n"


def flexarm_patched(patch: str, *args: str, cwd) -> subprocess.CompletedProcess:
    """``flexarm ARGS`` in a fresh interpreter, after running ``patch`` (Python) in it."""
    code = f"import sys\n{textwrap.dedent(patch)}\nfrom flexarm_pin.cli import main\nsys.exit(main({list(args)!r}))\n"
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True)


def test_the_kinds_of_error():
    assert issubclass(ConfigError, ValueError) and issubclass(ModelError, ValueError)
    assert all(issubclass(k, FlexarmError) for k in (ConfigError, ModelError, SimulationError, FitError))
    assert issubclass(SimulationStalled, SimulationDiverged)  # callers that catch a divergence catch a stall
    assert issubclass(SimulationInterrupted, KeyboardInterrupt) and issubclass(SimulationInterrupted, SimulationError)
    assert not issubclass(SimulationInterrupted, SimulationDiverged)


def test_the_package_errors_that_are_bad_input_are_config_errors():
    from flexarm_pin.control.user_code import UserCodeError
    from flexarm_pin.design.lqg import LQGDesignError
    from flexarm_pin.identify.records import RecordError
    from flexarm_pin.studies.sweep.signal_metrics import MetricError

    assert all(issubclass(k, ConfigError) for k in (UserCodeError, LQGDesignError, RecordError, MetricError))


def test_a_bug_escaping_a_command_keeps_its_traceback_and_is_no_user_error(tmp_path):
    """A numpy shape error (a ValueError, but none of the package's) is a bug: Python's traceback, exit 1, not 2."""
    (tmp_path / "sc.toml").write_text(SCENARIO)
    patch = """
        import numpy as np
        import flexarm_pin.config.scenario as scenario
        def shape_bug(*args, **kw):
            return np.zeros(3) + np.zeros(2)
        scenario.run_scenario = shape_bug
    """
    res = flexarm_patched(patch, "simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=tmp_path)
    assert res.returncode not in (0, 2), res.stderr
    assert res.stderr.startswith("Traceback (most recent call last):") and "in shape_bug" in res.stderr
    assert res.stderr.strip().splitlines()[-1].startswith("ValueError: operands could not be broadcast together")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]


def test_bad_input_is_one_line_exit_2_and_no_output(tmp_path):
    (tmp_path / "sc.toml").write_text(SCENARIO.replace("duration = 0.2", "duration = -1"))
    res = flexarm_patched("", "simulate", "sc.toml", "-o", "run.npz", cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == "", res.stderr
    assert res.stderr.count("\n") == 1 and res.stderr.startswith("flexarm simulate: error: simulation.duration ")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]
    res = flexarm_patched("", "simulate", "sc.toml", "-o", "run.mat", cwd=tmp_path)  # the command's own check
    assert res.returncode == 2 and res.stderr == (
        "flexarm simulate: error: output run.mat must end in .npz (flexarm export converts a run to .mat or .csv)\n"
    )


def test_ctrl_c_in_a_run_exits_130_and_keeps_what_was_computed(tmp_path, capsys, monkeypatch):
    """A KeyboardInterrupt from inside the integration, once the run passes 0.1 s: the samples up to there
    are saved, said so in one line, and the command exits 130."""
    from flexarm_pin.cli import main
    from flexarm_pin.simulation.results import RunResult
    from flexarm_pin.simulation.stepper import ImexBdf

    attempt = ImexBdf.attempt

    def interrupted_after_a_while(self, *args, **kw):
        if self.time > 0.1:
            raise KeyboardInterrupt
        return attempt(self, *args, **kw)

    monkeypatch.setattr(ImexBdf, "attempt", interrupted_after_a_while)
    (tmp_path / "sc.toml").write_text(SCENARIO)
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 130
    out, err = capsys.readouterr()
    run = RunResult.load(tmp_path / "run.npz")
    assert run.status == "interrupted" and 0.1 <= run.t[-1] < 0.12
    assert run.meta["scenario"] == str(tmp_path / "sc.toml") and "simulation" in run.meta  # the scenario's metadata too
    np.testing.assert_allclose(run.t, np.arange(len(run.t)) * 0.01, atol=1e-12)  # every sample up to there
    assert out.startswith(f"wrote {tmp_path / 'run.npz'} (partial: interrupted at t = ")
    assert err == f"flexarm simulate: interrupted at t = {run.t[-1]:.3f} s; saved what was computed\n"


@pytest.mark.parametrize("kind", ["plain", "simulation"])
def test_ctrl_c_elsewhere_is_one_line_and_exit_130(tmp_path, kind):
    """Outside a run too (here while building the arm): no traceback, exit 130."""
    (tmp_path / "sc.toml").write_text(SCENARIO)
    raised = "KeyboardInterrupt" if kind == "plain" else "SimulationInterrupted(0.5)"
    patch = f"""
        import flexarm_pin.config.scenario as scenario
        from flexarm_pin.errors import SimulationInterrupted
        def interrupted(*args, **kw):
            raise {raised}
        scenario.scenario_arm = interrupted
    """
    res = flexarm_patched(patch, "simulate", "sc.toml", "-o", "run.npz", "--quiet", cwd=tmp_path)
    said = "interrupted" if kind == "plain" else "simulation interrupted at t = 0.5 s"
    assert res.returncode == 130 and res.stderr == f"flexarm simulate: {said}\n", res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sc.toml"]
