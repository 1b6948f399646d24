"""A study of the hanging link (examples/vertical_link) on 2 Dask workers equals, point by point, a
separate ``flexarm simulate`` of that point.

The rig's two studies vary the strip's EI by +-20 % and the tip block's mass:
``move_study.toml`` drives the motor along ``angles.csv`` (``[input] motor_angles``, from the hanging
equilibrium, ``[initial] equilibrium = true``); ``hold_study.toml`` runs the LQR of ``lqr.py``
(``controller = "lqr.py:make"``, the nominal rig's gain) released 0.3 rad off (``[initial] theta``).
With one motor these are two studies: a prescribed motor's torque is an output, so a controller
has nothing to drive during a prescribed move.  Each reports ``residual_peak_to_peak`` of the
tip accelerometer.  The reference of each point is its own arm file, written here by editing the
text of ``arm.toml``, and its own ``flexarm simulate`` (with ``--controller lqr.py:make`` for the
closed loop); its metrics are recomputed here with numpy from that run's sensor columns.  Measured:
the runs' arrays agree exactly (largest difference 0).  A third check runs a ``[control]`` PD with
``[initial] equilibrium = true`` through a study's points, in this process.
"""

from __future__ import annotations

import csv
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.simulation.results import RunResult

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "vertical_link"
EI_KEY, MASS_KEY = "arm.links.EI", "arm.links[1].end_body.mass"
SAME = 1e-12  # a point and its separate run: the same arithmetic, to rounding
COLUMNS = ("t", "q", "v", "tau", "ends", "sensor_tip_acc", "sensor_root_gauge", "sensor_encoder")


@pytest.fixture(scope="module")
def rig(tmp_path_factory) -> Path:
    """The example's folder, with the LQR's gain designed on the nominal rig as the walk-through does."""
    pytest.importorskip("control")  # lqr.py designs with python-control
    work = tmp_path_factory.mktemp("vertical_link")
    for source in EXAMPLE.iterdir():
        if source.is_file() and source.suffix in (".toml", ".csv", ".py"):
            shutil.copy(source, work / source.name)
    linearize = ["linearize", str(work / "arm.toml"), "--motor-angles", "-1.5707963", "--equilibrium"]
    assert main([*linearize, "--outputs", "motor_angles,tip_position", "-o", str(work / "lin.npz")]) == 0
    done = subprocess.run([sys.executable, "lqr.py", "lin.npz"], cwd=work, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return work


def point_arm(work: Path, ei: float, mass: float) -> str:
    """arm.toml with the strip's EI and the block's mass replaced, by editing its text."""
    text = (work / "arm.toml").read_text()
    text, n_ei = re.subn(r"(?m)^EI = 1\.4 ", f"EI = {ei!r} ", text)
    text, n_mass = re.subn(r"end_body = \{ mass = 0\.05,", f"end_body = {{ mass = {mass!r},", text)
    assert n_ei == n_mass == 1
    return text


def run_separately(work: Path, scenario: str, index: int, ei: float, mass: float, controller: str | None) -> RunResult:
    """The point as its own arm file, scenario and ``flexarm simulate``."""
    (work / f"arm_{index}.toml").write_text(point_arm(work, ei, mass))
    text = (work / scenario).read_text()
    text, n = re.subn(r'(?m)^arm = "arm\.toml"', f'arm = "arm_{index}.toml"', text)
    assert n == 1
    (work / f"point_{index}.toml").write_text(text)
    command = ["simulate", str(work / f"point_{index}.toml"), "-o", str(work / f"point_{index}.npz"), "--quiet"]
    assert main(command + ([] if controller is None else ["--controller", str(work / controller)])) == 0
    return RunResult.load(work / f"point_{index}.npz")


def by_numpy(run, y: int, after: float) -> dict[str, float]:
    """The studies' metrics of a run file's arrays, computed here."""
    t, acc_y, gauge, tip_x = run["t"], run["sensor_tip_acc"][:, y], run["sensor_root_gauge"], run["ends"][:, -1, 0]
    outside = np.flatnonzero(np.abs(tip_x - tip_x[-1]) > 0.002)
    return {
        f"residual_peak_to_peak(sensor_tip_acc_y, after={after!r})": float(np.ptp(acc_y[t >= after])),
        "peak(sensor_root_gauge)": float(np.max(np.abs(gauge))),
        "rms(sensor_tip_acc_y)": float(np.sqrt(np.mean(acc_y**2))),
        "settling_time(tip_x, band=0.002)": float(t[outside[-1] + 1]) if outside.size else float(t[0]),
        "final(sensor_encoder)": float(run["sensor_encoder"][-1]),
    }


@pytest.mark.slow  # two 6-point studies, each on a 2-worker Dask cluster of its own
@pytest.mark.parametrize(
    "study, scenario, controller, after",
    [("move_study.toml", "move.toml", None, 1.2), ("hold_study.toml", "hold.toml", "lqr.py:make", 1.0)],
)
def test_each_point_of_the_rig_study_equals_its_own_simulate(rig, capsys, study, scenario, controller, after):
    out = rig / f"{Path(study).stem}_out"
    assert main(["sweep", str(rig / study), "-o", str(out), "--workers", "2"]) == 0
    err = capsys.readouterr().err
    assert "on 2 Dask workers" in err and "note:" not in err  # the rig gives every value: nothing fell back
    with open(out / "results.csv") as f:
        rows = list(csv.DictReader(f))
    metric = f"residual_peak_to_peak(sensor_tip_acc_y, after={after!r})"  # as the study file writes it
    eis, masses = sorted({float(r[EI_KEY]) for r in rows}), sorted({float(r[MASS_KEY]) for r in rows})
    assert eis == pytest.approx([1.12, 1.4, 1.68], rel=1e-15) and len(masses) >= 2 and len(rows) == 3 * len(masses)
    residuals, worst = [], 0.0
    for i, row in enumerate(rows):
        assert row["status"] == "ok", row["error"]
        point = RunResult.load(out / "runs" / f"{row['key']}.npz")
        alone = run_separately(rig, scenario, i, float(row[EI_KEY]), float(row[MASS_KEY]), controller)
        with np.load(out / "runs" / f"{row['key']}.npz") as a, np.load(rig / f"point_{i}.npz") as b:
            for name in COLUMNS:
                assert a[name].shape == b[name].shape, name
                worst = max(worst, float(np.max(np.abs(a[name] - b[name]), initial=0.0)))
                np.testing.assert_allclose(a[name], b[name], rtol=0, atol=SAME, err_msg=name)
            expected = by_numpy(b, alone.meta["sensor_axes"]["sensor_tip_acc"].index("y"), after)
        given = [m for m in expected if m in row]  # the study's metrics, over the sensors and the tip
        assert metric in given and len(given) == 3, given
        for m in given:
            assert float(row[m]) == pytest.approx(expected[m], rel=SAME, abs=0), (row["key"], m)
        residuals.append(expected[metric])
        assert point.meta["initial"] == alone.meta["initial"]
        if controller is not None:
            assert point.meta["controller"]["sha256"] == alone.meta["controller"]["sha256"]
    # the study varies what it says: the residual vibration differs from point to point
    assert min(residuals) > 0 and np.ptp(residuals) > 0.1 * max(residuals)
    print(f"{study}: {len(rows)} points, largest difference to the separate runs {worst:.3g}")
    record = json.loads((out / "study.json").read_text())
    assert record["metrics"][0] == metric


PD_STUDY = """
[study]
scenario = "pd.toml"
save_runs = true
metrics = ["final(sensor_encoder)", "peak(sensor_root_gauge)"]

[parameters]
"control.theta_ref[1]" = [-1.7, -1.4]
"arm.links[1].end_body.mass" = [0.04, 0.06]
"""

PD_SCENARIO = """
arm = "arm.toml"
[simulation]
duration = 0.3
[control]
kp = 8.0
kd = 0.4
theta_ref = [{theta_ref}]
[initial]
equilibrium = true                # the closed loop's equilibrium under the PD, found from theta_ref
"""


def test_a_control_table_and_the_closed_loop_equilibrium_in_a_study_are_those_of_simulate(rig, tmp_path):
    """A [control] PD and [initial] equilibrium = true: each point (run here, in this process) starts at
    rest in its own closed-loop equilibrium, as its own ``flexarm simulate`` does."""
    from flexarm_pin.studies import sweep

    shutil.copy(rig / "arm.toml", tmp_path / "arm.toml")
    (tmp_path / "pd.toml").write_text(PD_SCENARIO.format(theta_ref=-1.5707963))
    (tmp_path / "study.toml").write_text(PD_STUDY)
    points = sweep.load_study(tmp_path / "study.toml").points()
    assert len(points) == 4
    for i, p in enumerate(points):
        record = sweep.run_point(p.spec, runs_dir=str(tmp_path))
        assert record["status"] == "ok", record["error"]
        (tmp_path / f"arm_{i}.toml").write_text(point_arm(rig, 1.4, p.values[MASS_KEY]))
        (tmp_path / f"pd_{i}.toml").write_text(
            PD_SCENARIO.format(theta_ref=repr(p.values["control.theta_ref[1]"])).replace("arm.toml", f"arm_{i}.toml")
        )
        assert main(["simulate", str(tmp_path / f"pd_{i}.toml"), "-o", str(tmp_path / f"pd_{i}.npz"), "--quiet"]) == 0
        with np.load(tmp_path / f"{p.key}.npz") as a, np.load(tmp_path / f"pd_{i}.npz") as b:
            for name in COLUMNS:
                np.testing.assert_allclose(a[name], b[name], rtol=0, atol=SAME, err_msg=name)
            meta = json.loads(str(b["meta"]))
            assert meta["initial_equilibrium"]["closed_loop"] is True
            # at rest in its equilibrium: the motor stays at the angle the equilibrium found
            assert np.ptp(b["q"][:, 0]) < 1e-9
            assert record["metrics"]["final(sensor_encoder)"] == float(b["sensor_encoder"][-1])
            assert record["metrics"]["peak(sensor_root_gauge)"] == float(np.max(np.abs(b["sensor_root_gauge"])))
