"""Multi-start identification: Latin-hypercube starts within the bounds (seeded), the distinct minima listed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from identify_rigs import STRAIN_FILTER, off, rigid_flexible, write_rig

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import distinct_minima, latin_hypercube
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
PARAMETERS = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}


def test_latin_hypercube_fills_one_stratum_per_start_in_every_coordinate_and_is_seeded(tmp_path):
    true = rigid_flexible(segments=3)
    config, _ = write_rig(tmp_path, true, true, sensors=SENSORS, parameters=PARAMETERS, duration=0.3,
                          fit_window=(0.0, 0.3), validation_window=(0.2, 0.3))  # fmt: skip
    problem = IdentifyProblem.from_spec(load_identify(config))
    lower, upper = problem.bounds
    z = latin_hypercube(problem, 7, 3)
    assert z.shape == (7, 2) and np.all((z >= lower) & (z <= upper))
    strata = np.floor((z - lower) / (upper - lower) * 7).astype(int)
    assert all(sorted(strata[:, j]) == list(range(7)) for j in range(2))
    np.testing.assert_array_equal(latin_hypercube(problem, 7, 3), z)
    assert not np.array_equal(latin_hypercube(problem, 7, 4), z)


def test_distinct_minima_groups_fits_within_a_standard_error_of_the_best_of_each():
    z = np.array([[0.0, 0.0], [0.5, -0.5], [3.0, 0.0], [0.2, 0.1], [3.1, 0.2]])
    costs = np.array([10.0, 10.5, 12.0, 10.1, 11.9])
    assert distinct_minima(z, costs, np.array([1.0, 1.0])) == [[0, 3, 1], [4, 2]]
    assert distinct_minima(z, costs, np.array([0.01, 0.01])) == [[0], [3], [1], [4], [2]]


def three_starts(tmp_path, extra: str = "") -> tuple[subprocess.CompletedProcess, Path]:
    """``flexarm identify`` of EI and the payload mass on a 1 s record (too little rest for the pre-fit), from EI
    60 % high and the mass 30 % low, with three seeded starts; the finished process and the output folder."""
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, off(true, ei=1.6, mass=0.7), sensors=SENSORS, parameters=PARAMETERS, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0), extra="[fit]\nstarts = 3\nseed = 2" + extra,
    )  # fmt: skip
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "identify", str(config), "-o", str(out), "--quiet"],
        capture_output=True, text=True,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done, out


def test_multistart_finds_the_true_minimum_that_the_first_start_misses(tmp_path):
    """EI and the payload mass on a 1 s record (too little rest for the pre-fit) from EI 60 % high and the
    mass 30 % low: that start ends in a local minimum (measured: EI 11.9, cost 4e6). Two Latin-hypercube
    starts within the bounds (EI 0.5-50, mass 0.01-1) both reach the truth (cost 2022 for 2002 residuals):
    two distinct minima listed, the best one the result, clearly lower, and a warning says so."""
    done, out = three_starts(tmp_path)
    assert "warning: 2 distinct minima from 3 starts" in done.stderr and "the best is clearly lower" in done.stderr
    summary = json.loads((out / "fit.json").read_text())
    starts = summary["multistart"]
    assert [r["start"] for r in starts["runs"]] == [1, 2, 3]
    assert np.allclose(starts["runs"][0]["start_values"], [8.0, 0.105])  # the config's start
    assert len({tuple(r["start_values"]) for r in starts["runs"]}) == 3
    best, other = starts["minima"]
    assert sorted(best["starts"]) == [2, 3] and other["starts"] == [1]
    assert abs(best["values"][0] / 5.0 - 1) < 0.01 and abs(best["values"][1] / 0.15 - 1) < 0.02
    assert other["cost"] > 100 * best["cost"] and not starts["best_two_indistinguishable"]
    assert starts["cost_gap_over_variance"] > starts["chi2_95"]
    assert [p["value"] for p in summary["parameters"]] == best["values"]  # the result is the best minimum
    assert summary["prefit"]["applied"] is False and summary["prefit"]["reason"] != "off"  # the first start's
    report = (out / "report.md").read_text()
    assert "## Multi-start" in report
    stops = "; ".join(f"{r['start']}: {r['status']}, cost {r['cost']:.6g}" for r in starts["runs"])
    assert f"How each start stopped: {stops}." in report and all(r["status"] in report for r in starts["runs"])


def test_starts_that_stop_at_max_iterations_are_named_in_the_warning_and_the_report(tmp_path):
    """One iteration per start: a start that stops there is not at a minimum, and the distinct-minima
    warning and report.md say so, start by start."""
    done, out = three_starts(tmp_path, "\nmax_iterations = 1")
    runs = json.loads((out / "fit.json").read_text())["multistart"]["runs"]
    stopped = [r["start"] for r in runs if r["status"] == "max_iterations"]
    assert stopped, runs  # one iteration from these starts reaches no minimum
    assert f"starts {stopped} stopped at max_iterations, not at a minimum" in done.stderr, done.stderr
    report = (out / "report.md").read_text()
    assert all(f"{k}: max_iterations" in report for k in stopped)
