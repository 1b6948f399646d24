"""Identification windows that do not leak: the pre-fit, the noise levels and the runs of the fit use the
fit window only; the validation windows and held-out records (role = "validation") are simulated once,
after the fit."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.prefit import modal_prefit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.synthetic import synthetic_record, write_record

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
EI_ONLY = {"arm.links[2].EI": (0.5, 50.0)}


def cli(*args):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *map(str, args)], capture_output=True, text=True)


def test_a_quiet_stretch_only_in_the_validation_window_is_not_used_by_the_prefit(tmp_path):
    """The motors rest from 0.9 s on; the start model's 4.6 Hz needs 0.66 s of rest. With the fit window
    0-1.2 s the only long rest lies in the validation window: the pre-fit is skipped, the reason printed
    and in fit.json. The same record with the fit window 0-2 s: the pre-fit finds the rest and applies."""
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path / "rig", true, true, sensors=SENSORS, parameters=EI_ONLY, duration=2.0,
        fit_window=(0.0, 1.2), validation_window=(1.2, 2.0),
    )  # fmt: skip
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert "note: the modal pre-fit was skipped: no record has the motors at rest" in done.stderr, done.stderr
    prefit = json.loads((out / "fit.json").read_text())["prefit"]
    assert not prefit["applied"] and "inside its fit window" in prefit["reason"]
    assert "Not applied: no record has the motors at rest" in (out / "report.md").read_text()

    wide = config.read_text().replace("fit_window = [0.0, 1.2]", "fit_window = [0.0, 2.0]")
    config.write_text(wide)
    applied = modal_prefit(IdentifyProblem.from_spec(load_identify(config)))
    assert applied["applied"] and applied["segment_s"][0] > 0.85, applied


def test_the_fit_simulates_only_its_window_and_the_held_out_record_once_after(tmp_path, monkeypatch):
    """Every simulation the fit runs covers 0 to the fit window's end (1.0 s), counted, not timed; their
    number is fit.json's simulations. After the fit: the nominal and fitted runs to the validation
    window's end (1.5 s) and of the held-out record (role = "validation", 1.2 s), two each, and the
    discretization check's one adaptive run of the fit window."""
    import flexarm_pin.identify.problem as problem
    from flexarm_pin.identify.outputs import identify_to_dir

    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, replace(true), sensors=SENSORS, parameters=EI_ONLY, duration=1.5,
        fit_window=(0.0, 1.0), validation_window=(1.0, 1.5),
    )  # fmt: skip
    from identify_rigs import moves

    header, rows, _ = synthetic_record(true, moves(), duration=1.2, sensors=SENSORS, noise=0.01, seed=2)
    write_record(tmp_path / "held_out.csv", header, rows)
    config.write_text(config.read_text() + '[[record]]\nfile = "held_out.csv"\nrole = "validation"\n')
    spec = replace(load_identify(config), workers=0)
    assert [r.role for r in spec.records] == ["fit", "validation"] and spec.records[1].fit_window is None
    assert spec.records[1].validation_window == pytest.approx((0.0, 1.2))

    durations: list[float] = []
    real = problem.simulate

    def counted(*args, duration, **kw):
        durations.append(round(duration, 9))
        return real(*args, duration=duration, **kw)

    monkeypatch.setattr(problem, "simulate", counted)
    summary = identify_to_dir(spec, tmp_path / "out")
    n_fit = summary["fit"]["simulations"]
    assert durations[:n_fit] == [1.0] * n_fit  # the fit: the fit window only, every simulation
    assert sorted(durations[n_fit:]) == [1.0, 1.2, 1.2, 1.5, 1.5]
    assert len(durations) == n_fit + 5
    held = [r for r in summary["residual_rms"]["validation"] if r["record"] == "held_out"]
    assert {r["signal"] for r in held} == set(SENSORS) and all(r["rms_over_noise"] < 1.5 for r in held)
    assert not any(r["record"] == "held_out" for r in summary["residual_rms"]["fit"])
    assert [r["role"] for r in summary["records"]] == ["fit", "validation"]


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        ('role = "test"', "record[1].role must be one of"),
        ("bias_window = [0.5, 1.2]", "ends after the fit window"),
        ('role = "validation"', 'every record has role = "validation"'),
    ],
)
def test_bad_roles_and_leaking_bias_windows_are_refused(tmp_path, extra, message):
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters=EI_ONLY, duration=1.5, fit_window=(0.0, 1.0),
        validation_window=(1.0, 1.5), record_extra=extra,
    )  # fmt: skip
    done = cli("identify", config, "-o", tmp_path / "out")
    assert done.returncode == 2 and message in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def test_noise_levels_come_from_the_fit_window(tmp_path):
    """Noise added only after the fit window's end leaves the estimated noise level unchanged."""
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters=EI_ONLY, duration=1.5, fit_window=(0.0, 1.0),
        validation_window=(1.0, 1.5),
    )  # fmt: skip
    before = IdentifyProblem.from_spec(load_identify(config)).sigma
    lines = (tmp_path / "record.csv").read_text().splitlines()
    rng = np.random.default_rng(3)
    column = lines[0].split(",").index("root_moment_2")
    for k in range(1, len(lines)):
        cells = lines[k].split(",")
        if float(cells[0]) > 1.01:
            cells[column] = repr(float(cells[column]) + rng.normal(0, 1.0))
            lines[k] = ",".join(cells)
    (tmp_path / "record.csv").write_text("\n".join(lines) + "\n")
    after = IdentifyProblem.from_spec(load_identify(config)).sigma
    assert after[0]["root_moment_2"] == before[0]["root_moment_2"]


def test_one_word_for_simulations_and_one_for_iterations(tmp_path):
    """fit.max_evaluations (the former name) is read as max_iterations with a note line; the fit stops
    after that many optimizer iterations; fit.json, the log, the progress and the summary line count
    simulations and iterations, and simulations = iterations' Jacobians (p + 1 each) and line searches."""
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, replace(true, links=(true.links[0], replace(true.links[1], EI=8.0))), sensors=SENSORS,
        parameters=EI_ONLY, duration=1.0, fit_window=(0.0, 1.0), validation_window=(0.5, 1.0),
        extra='[fit]\nmax_evaluations = 2\nprefit = "none"',
    )  # fmt: skip
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out)
    assert done.returncode == 0, done.stderr
    assert "note: fit.max_evaluations is read as fit.max_iterations" in done.stderr
    fit = json.loads((out / "fit.json").read_text())["fit"]
    assert fit["status"] == "max_iterations" and fit["iterations"] == 2 and "evaluations" not in fit
    assert [e["iteration"] for e in fit["log"]] == [1, 2] and fit["log"][-1]["simulations"] <= fit["simulations"]
    assert fit["simulations"] >= 2 * 2  # two Jacobians of one column, each with its point
    assert "iteration   2:" in done.stderr and f"{fit['log'][1]['simulations']} simulations" in done.stderr
    assert f"{fit['simulations']} simulations, 2 iterations" in done.stdout
    progress = "\n".join(line for line in done.stderr.splitlines() if not line.startswith("note:"))
    assert "evaluation" not in progress + done.stdout + (out / "report.md").read_text()
    both = config.read_text().replace("max_evaluations = 2", "max_evaluations = 2\nmax_iterations = 3")
    config.write_text(both)
    refused = cli("identify", config, "-o", tmp_path / "out2")
    assert refused.returncode == 2 and "give max_iterations only" in refused.stderr
