"""The walk-through of ``examples/vertical_link`` runs as written, and says what its commands give.

Every ``$ `` line of the ``console`` blocks of its README runs, in order, in a copy of the folder,
through a shell with this interpreter's ``flexarm`` and ``python`` first on the PATH: exit 0, and
every file a command names for output (``-o``, ``--plot``, ``>``) is there afterwards. The README's
"Your own rig" section is those same commands. The figures the walk-through quotes are then
recomputed from the files the commands wrote (the modes' own checks against beam theory are in
``tests/test_operating_point.py``; the LQR's against the held torque alone in ``tests/test_hanging_lqr.py``).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import flexarm_pin as fa

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "vertical_link"
HANGING = -1.5707963  # rad: the motor angle the walk-through linearizes at
OUTPUT_FLAGS = ("-o", "--output", "--plot", ">")


def console_commands(markdown: str) -> list[str]:
    """The ``$ `` lines of the fenced ``console`` blocks (indented too, as in a list), in order, the prompt removed."""
    blocks = re.findall(r"```console\n(.*?)```", markdown, flags=re.S)
    lines = [line.strip() for block in blocks for line in block.splitlines()]
    return [line[2:].strip() for line in lines if line.startswith("$ ")]


def outputs_named(command: str) -> list[str]:
    """The paths a command line names for output."""
    words = shlex.split(command)
    return [words[i + 1] for i, word in enumerate(words[:-1]) if word in OUTPUT_FLAGS]


def own_rig_commands() -> list[str]:
    """The commands of the top README's "Your own rig" section, as run from the example's folder."""
    section = (ROOT / "README.md").read_text().split("## Your own rig", 1)[1].split("\n## ", 1)[0]
    return console_commands(section)


def test_the_readme_own_rig_steps_are_the_walk_through_commands():
    walk = console_commands((EXAMPLE / "README.md").read_text())
    steps = own_rig_commands()
    assert len(steps) >= 5
    missing = [c for c in steps if c not in walk]
    assert not missing, f"README commands not in examples/vertical_link/README.md: {missing}"


def test_console_commands_and_their_outputs_are_read_from_markdown():
    text = "intro\n```console\n$ flexarm show a.toml\n$ flexarm modes a.toml > m.json\nprinted\n```\n```bash\n$ no\n```\n"
    text += "1. a step\n\n   ```console\n   $ flexarm plot r.npz -o f\n   ```\n"
    assert console_commands(text) == ["flexarm show a.toml", "flexarm modes a.toml > m.json", "flexarm plot r.npz -o f"]
    assert outputs_named("flexarm modes a.toml --plot dir > m.json") == ["dir", "m.json"]
    assert outputs_named("flexarm simulate s.toml -o run.npz") == ["run.npz"]


def walk(work: Path) -> list[str]:
    """Copy the example folder to ``work`` and run every command of its README there, in order."""
    for source in EXAMPLE.iterdir():
        if source.is_file() and source.name != "README.md":
            shutil.copy(source, work / source.name)
    commands = console_commands((EXAMPLE / "README.md").read_text())
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    env["MPLBACKEND"] = "Agg"
    for command in commands:
        done = subprocess.run(["bash", "-c", command], cwd=work, env=env, capture_output=True, text=True)
        assert done.returncode == 0, f"{command}\n{done.stderr}"
        assert "note:" not in done.stderr, f"{command}: a rig value fell back to the paper's\n{done.stderr}"
        for name in outputs_named(command):
            out = work / name
            assert (out.is_file() and out.stat().st_size > 0) or (out.is_dir() and any(out.iterdir())), (command, name)
    return commands


@pytest.mark.slow  # about 45 s of one core: the slow step of .ci/run keeps the quick suite within its bound
def test_the_walk_through_runs_as_written_and_gives_what_it_says(tmp_path):
    """One test, so that the commands run once whichever worker takes it."""
    pytest.importorskip("control")  # step 3 designs the LQR with python-control
    commands = walk(tmp_path)
    check_steps(commands)
    check_modes(tmp_path)
    check_move(tmp_path)
    check_lqr(tmp_path)
    check_identify(tmp_path)
    check_sweeps(tmp_path)


def check_steps(commands: list[str]) -> None:
    assert commands[0] == "flexarm show arm.toml"
    for word in ("show", "generate", "modes", "linearize", "simulate", "plot", "export", "identify", "sweep"):
        assert any(c.startswith(f"flexarm {word} ") for c in commands), word
    assert "python lqr.py lin.npz" in commands
    assert any("--controller lqr.py:make" in c for c in commands)


def check_modes(work: Path) -> None:
    """The modes are at the hanging equilibrium, quoted to their digits, and those of the linear model."""
    locked = json.loads((work / "modes.json").read_text())
    free = json.loads((work / "modes_free.json").read_text())
    for modes, held in ((locked, [1]), (free, [])):
        configuration = modes["configuration"]
        assert configuration["equilibrium"] is True and configuration["held_motors"] == held
        assert configuration["equilibrium_residual"] < 1e-9
    assert locked["configuration"]["motor_angles"] == [HANGING]
    # the free motor settles too, turned by the block's offset
    settled = free["configuration"]["motor_angles"][0]
    assert f"{settled - HANGING:.1g}" == "-0.008"
    # the figures the walk-through quotes, to its digits
    assert [float(f"{f:.3g}") for f in locked["frequencies_hz"]] == [2.69, 21.6, 63.9]
    assert [float(f"{f:.3g}") for f in free["frequencies_hz"]] == [0.681, 9.06, 24.4]

    lin = fa.LinearModel.load(work / "lin.npz")
    assert lin.configuration["equilibrium"] is True and lin.configuration["motor_angles"] == [HANGING]
    np.testing.assert_allclose(lin.q0, locked["configuration"]["q"], rtol=0, atol=1e-12)
    eig = np.linalg.eigvals(lin.A)
    oscillating = np.sort(np.abs(eig[eig.imag > 1e-6])) / (2 * np.pi)
    # the free modes are about the free motor's own equilibrium, 0.008 rad from the model's point
    np.testing.assert_allclose(oscillating[:3], free["frequencies_hz"], rtol=1e-4)


def check_move(work: Path) -> None:
    """The move records every instrument, from rest; plot and export show them."""
    with np.load(work / "move.npz") as run:
        acc, gauge, encoder, t = run["sensor_tip_acc"], run["sensor_root_gauge"], run["sensor_encoder"], run["t"]
        meta = json.loads(str(run["meta"]))
    assert acc.shape == (len(t), 2) and gauge.shape == encoder.shape == (len(t),)
    assert meta["initial_equilibrium"]["equilibrium_residual"] < 1e-9
    # at rest the accelerometer reads g along the upward vertical; its x axis points down the strip.
    # 1e-6: the spline through angles.csv starts with about 2e-7 rad/s^2, and the rows are rounded to 1e-7 rad
    assert np.linalg.norm(acc[0]) == pytest.approx(9.81, rel=1e-6)
    assert acc[0, 0] == pytest.approx(-9.81, rel=1e-3)  # the axis: its last rod hangs 2e-3 rad off vertical
    for name in ("tip_acc", "root_gauge", "encoder"):
        assert (work / "figures" / f"sensor_{name}.png").is_file(), name
    header = (work / "hold.csv").read_text().splitlines()[0]
    assert "sensor_tip_acc" in header and "sensor_root_gauge" in header and "sensor_encoder" in header


def check_lqr(work: Path) -> None:
    """The LQR brings the tip back within 2 mm of its equilibrium after 1 s."""
    arm = fa.ArmModel.from_params(fa.load_arm(work / "arm.toml"))
    lin = fa.LinearModel.load(work / "lin.npz")
    tip_eq = arm.ends(np.asarray(lin.q0))[-1]
    with np.load(work / "hold.npz") as run:
        t, tip = run["t"], run["ends"][:, -1]
        meta = json.loads(str(run["meta"]))
    assert meta["status"] == "ok" and meta["controller"]["spec"] == "lqr.py:make"
    assert t[-1] == pytest.approx(1.5)
    error = np.linalg.norm(tip - tip_eq, axis=1)
    assert error[0] > 0.1  # released 0.3 rad off: 0.18 m at the tip
    assert np.max(error[t > 1.0]) < 2e-3, np.max(error[t > 1.0])


def check_sweeps(work: Path) -> None:
    """Both studies ran every point (each point against its own simulate: tests/test_rig_study.py)."""
    import csv

    for study in ("move_study", "hold_study"):
        with open(work / study / "results.csv") as f:
            rows = list(csv.DictReader(f))
        assert len(rows) == 6 and all(r["status"] == "ok" for r in rows), study
        assert all(
            float(r["residual_peak_to_peak(sensor_tip_acc_y, after=" + ("1.2" if study == "move_study" else "1.0") + ")"]) > 0
            for r in rows
        )


def check_identify(work: Path) -> None:
    """The fit finds the EI the record was made with, to the digits quoted, from 14 % off."""
    fit = json.loads((work / "fit" / "fit.json").read_text())
    (parameter,) = fit["parameters"]
    assert fit["fit"]["status"] == "converged" and parameter["start"] == 1.2
    assert f"{parameter['value']:.6g}" == "1.40005" and parameter["standard_error"] < 2e-6
    assert fa.load_arm(work / "fit" / "identified.toml").links[0].EI == parameter["value"]
