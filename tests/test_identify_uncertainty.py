"""Uncertainty that says what it is: the Newey-West (HAC) sandwich against an independent implementation and
against the Monte Carlo spread of a regression with AR(1) errors; the whiteness warning and the HAC
standard errors of a fit to a record with coloured noise; where each noise level comes from."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import hac_covariance, hac_lags, lag1_autocorrelation
from flexarm_pin.identify.synthetic import write_record

PHI = 0.9  # AR(1) coefficient of the coloured noise


def ar1(rng, n: int, phi: float, sigma: float) -> np.ndarray:
    """AR(1) noise of marginal standard deviation sigma, started in its stationary distribution."""
    e = rng.normal(0.0, sigma * np.sqrt(1 - phi**2), n)
    x = np.empty(n)
    x[0] = rng.normal(0.0, sigma)
    for k in range(1, n):
        x[k] = phi * x[k - 1] + e[k]
    return x


def newey_west(X: np.ndarray, u: np.ndarray, lags: int, series: list[int]) -> np.ndarray:
    """Textbook Newey-West: (X'X)^-1 [sum_l w_l sum_t x_t u_t u_(t-l) x_(t-l)'] (X'X)^-1 n / (n - p), in loops."""
    n, p = X.shape
    meat = np.zeros((p, p))
    first = 0
    for length in series:
        for t in range(first, first + length):
            for lag in range(0, lags + 1):
                s = t - lag
                if s < first:
                    break
                w = 1.0 if lag == 0 else 1.0 - lag / (lags + 1)
                term = w * u[t] * u[s] * np.outer(X[t], X[s])
                meat += term if lag == 0 else term + term.T
        first += length
    bread = np.linalg.inv(X.T @ X)
    return bread @ meat @ bread * n / (n - p)


def test_hac_covariance_is_newey_west_and_covers_the_monte_carlo_spread():
    """y = X b + e, X an intercept and a slow sine, e AR(1) (phi 0.9); 300 seeded replications.

    One replication: the package's sandwich equals the loop implementation above to 1e-10, two series
    kept apart.  Over the replications, the spread of b-hat (Monte Carlo, the truth) against the mean
    standard errors: the white formula's are 2.5 to 4 times too small; the plain Bartlett HAC ones 16-18 %
    small, the prewhitened ones (the default) within 10 %."""
    rng = np.random.default_rng(11)
    n, reps = 1500, 300
    t = np.arange(n) / 100.0
    X = np.column_stack([np.ones(n), np.sin(2 * np.pi * 0.3 * t)])
    b_true = np.array([0.5, -1.0])

    e = ar1(rng, n, PHI, 1.0)
    y = X @ b_true + e
    b = np.linalg.lstsq(X, y, rcond=None)[0]
    u = y - X @ b
    ours, lags = hac_covariance(-X, u, [700, 800], lags=25, prewhiten=False)  # J = dr/db = -X
    np.testing.assert_allclose(ours, newey_west(X, u, 25, [700, 800]), rtol=1e-10)
    assert lags == 25

    estimates, white, plain, hac = [], [], [], []
    for _ in range(reps):
        y = X @ b_true + ar1(rng, n, PHI, 1.0)
        b = np.linalg.lstsq(X, y, rcond=None)[0]
        u = y - X @ b
        estimates.append(b)
        white.append(np.sqrt(np.diag(u @ u / (n - 2) * np.linalg.inv(X.T @ X))))
        lags = hac_lags(lag1_autocorrelation(u), n)
        plain.append(np.sqrt(np.diag(hac_covariance(-X, u, [n], lags=lags, prewhiten=False)[0])))
        hac.append(np.sqrt(np.diag(hac_covariance(-X, u, [n])[0])))
    spread = np.std(estimates, axis=0, ddof=1)
    ratio_white = np.mean(white, axis=0) / spread
    ratio_plain = np.mean(plain, axis=0) / spread
    ratio_hac = np.mean(hac, axis=0) / spread
    assert np.all(ratio_white < 0.4), ratio_white
    assert np.all(np.abs(ratio_plain - 1) < 0.25), ratio_plain  # measured 0.84, 0.82: Bartlett's known downward bias
    assert np.all(np.abs(ratio_hac - 1) < 0.1), ratio_hac  # prewhitened, measured 0.95, 0.94 (Monte Carlo scatter 4 %)


def cli(*args):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *map(str, args)], capture_output=True, text=True)


def coloured(folder, names, sigma_of, seed=4):
    """The record with AR(1) noise (phi 0.9) of sigma_of[name] added to the named signals."""
    lines = (folder / "record.csv").read_text().splitlines()
    header = lines[0].split(",")
    rows = np.array([[float(c) for c in row.split(",")] for row in lines[1:]])
    rng = np.random.default_rng(seed)
    for name in names:
        rows[:, header.index(name)] += ar1(rng, rows.shape[0], PHI, sigma_of[name])
    write_record(folder / "record.csv", header, rows)


SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}


def test_coloured_noise_gives_the_whiteness_warning_and_wider_hac_errors(tmp_path):
    """AR(1) noise (phi 0.9, 3 times the white noise) on both signals, the true model: the residuals'
    lag-1 autocorrelation is far above 0.1, a warning says they are not white, and the HAC standard error of
    EI is several times the white one. The bias window at rest gives the noise levels (said so)."""
    true = rigid_flexible(segments=3)
    config, levels = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.5,
        fit_window=(0.0, 1.0), validation_window=(1.0, 1.5), record_extra="bias_window = [0.0, 0.15]",
        extra='[fit]\nprefit = "none"',
    )  # fmt: skip
    coloured(tmp_path, SENSORS, {k: 3 * v for k, v in levels.items()})
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert "warning: the residuals are not white" in done.stderr, done.stderr
    summary = json.loads((out / "fit.json").read_text())
    stats = summary["statistics"]
    assert not stats["white"] and stats["lag1_autocorrelation"] > 0.5  # measured 0.68; white: below 0.1
    assert all(w["lag1_autocorrelation"] > 0.5 for w in stats["whiteness"])
    ei = summary["parameters"][0]
    assert ei["standard_error_hac"] > 2.5 * ei["standard_error"], ei
    assert {n["source"] for n in summary["noise"]} == {"bias window"}
    assert summary["noise_source"] == {name: "bias window" for name in SENSORS}
    report = (out / "report.md").read_text()
    assert "NOT white" in report and "HAC standard error" in report and "| bias window |" in report


def test_white_noise_gives_no_warning_and_hac_close_to_white(tmp_path):
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0), dt=2.5e-4, extra='[fit]\nprefit = "none"',
    )  # fmt: skip
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0 and "warning" not in done.stderr, done.stderr
    summary = json.loads((out / "fit.json").read_text())
    assert summary["statistics"]["white"] and abs(summary["statistics"]["lag1_autocorrelation"]) < 0.1
    ei = summary["parameters"][0]
    assert ei["standard_error_hac"] == pytest.approx(ei["standard_error"], rel=0.3)
    assert summary["noise_source"] == {name: "fourth differences" for name in SENSORS}


def test_the_noise_level_comes_from_the_right_source(tmp_path):
    """given > bias window at rest (inside the fit window) > fourth differences, the last refused for a
    signal its sensor or record says is filtered (the noise passed the filter: not white)."""
    true = rigid_flexible(segments=3)
    config, levels = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0),
    )  # fmt: skip
    text = config.read_text()
    problem = IdentifyProblem.from_spec(load_identify(config))
    assert problem.noise_sources[0] == {name: "fourth differences" for name in SENSORS}
    assert problem.sigma[0]["tip_acceleration_y"] == pytest.approx(levels["tip_acceleration_y"], rel=0.1)

    config.write_text(text.replace("[sensors.root_moment_2]", "[sensors.root_moment_2]\nfiltered = true"))
    with pytest.raises(ValueError, match=r"root_moment_2, a filtered signal \(sensors.root_moment_2.filtered\)"):
        IdentifyProblem.from_spec(load_identify(config))
    config.write_text(text.replace('file = "record.csv"', 'file = "record.csv"\nfiltered = true'))
    with pytest.raises(ValueError, match="a filtered signal"):
        IdentifyProblem.from_spec(load_identify(config))

    with_bias = text.replace('file = "record.csv"', 'file = "record.csv"\nfiltered = true\nbias_window = [0.0, 0.15]')
    config.write_text(with_bias.replace("[sensors.tip_acceleration_y]", "[sensors.tip_acceleration_y]\nnoise = 0.5"))
    problem = IdentifyProblem.from_spec(load_identify(config))
    assert problem.noise_sources[0] == {"root_moment_2": "bias window", "tip_acceleration_y": "given"}
    assert problem.sigma[0]["tip_acceleration_y"] == 0.5
    notes = " ".join(problem.spec.records[0].record.notes)
    assert "bias removed over 0-0.15 s: root_moment_2" in notes and "N m" in notes  # the model signal's unit
    measured = problem.spec.records[0].record.signals["root_moment_2"][:151]  # 0 .. 0.15 s at 1 kHz
    assert problem.sigma[0]["root_moment_2"] == pytest.approx(np.std(measured, ddof=1), rel=1e-12)
    assert problem.sigma[0]["root_moment_2"] == pytest.approx(levels["root_moment_2"], rel=0.2)


def test_a_sensor_read_in_its_own_unit_says_so_in_the_notes(tmp_path):
    """A gauge read through a gain is in the sensor's unit (unit = "rad"): the record's notes use it."""
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, true, sensors=SENSORS, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0), record_extra="bias_window = [0.0, 0.15]",
    )  # fmt: skip
    config.write_text(config.read_text().replace("[sensors.root_moment_2]", '[sensors.root_moment_2]\nunit = "rad"'))
    spec = load_identify(config)
    notes = [n for n in spec.records[0].record.notes if n.startswith("bias removed")]
    assert len(notes) == 1 and " rad" in notes[0] and "N m" not in notes[0], notes
    assert spec.units == {"root_moment_2": "rad"}
