"""Identification: synthetic round trips (records made by the model with known parameters), honest
standard errors, unidentifiable parameters reported, the modal pre-fit, messy inputs through the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from identify_rigs import STRAIN_FILTER, moves, off, rigid_flexible, two_flexible, write_rig

from flexarm_pin.cli import main
from flexarm_pin.config.files import load_arm
from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import fit
from flexarm_pin.identify.prefit import modal_prefit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.records import noise_level
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import MAX_RELATIVE_SE, statistics
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
PARAMETERS = {"arm.links[2].EI": (0.5, 50.0), "arm.links.damping": (0.01, 1.0), "arm.payload.mass": (0.01, 1.0)}


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


def fitted(config):
    problem = IdentifyProblem.from_spec(load_identify(config))
    result = fit(problem)
    return problem, result, statistics(problem, result)


def test_noise_level_of_white_noise_on_a_smooth_signal():
    rng = np.random.default_rng(0)
    t = np.arange(0, 20, 1e-3)  # the estimate's own scatter: about 2 % at 20 000 samples
    y = np.sin(2 * np.pi * 3 * t) + 0.5 * np.sin(2 * np.pi * 11 * t)
    for sigma in (1e-3, 1e-2):
        noisy = y + rng.normal(0, sigma, t.size)
        noisy[100:130] = np.nan  # a gap
        assert noise_level(noisy) == pytest.approx(sigma, rel=0.05)


def test_round_trip_rigid_then_flexible_link_through_the_command(tmp_path):
    """EI within 1 %, damping within 10 %, payload mass within 2 %; the validation residual at the noise
    level; the fit's 0.25 ms steps move no parameter by half a standard error (no warning);
    identified.toml loads with the arm loader, simulates and gives its modes."""
    true = rigid_flexible()
    start = off(true, ei=1.6, damping=2.0, mass=0.7)
    config, levels = write_rig(tmp_path / "rig", true, start, sensors=SENSORS, parameters=PARAMETERS, dt=2.5e-4)
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert "warning" not in done.stderr, done.stderr
    summary = json.loads((out / "fit.json").read_text())
    assert summary["fit"]["status"] == "converged" and summary["warnings"] == []
    assert all(d["error_over_noise"] < 0.2 for d in summary["discretization_check"]["signals"])
    assert all(abs(d["shift_over_se"]) < 0.5 for d in summary["discretization_check"]["parameters"])
    got = {p["key"]: p["value"] for p in summary["parameters"]}
    assert got["arm.links[2].EI"] == pytest.approx(5.0, rel=0.01)
    assert got["arm.links.damping"] == pytest.approx(0.1, rel=0.1)
    assert got["arm.payload.mass"] == pytest.approx(0.15, rel=0.02)
    assert all(p["identifiable"] for p in summary["parameters"])
    for r in summary["residual_rms"]["validation"]:
        assert r["rms"] / levels[r["signal"]] == pytest.approx(1.0, abs=0.15)  # at the true noise level
    nominal = {r["signal"]: r["rms"] for r in summary["residual_rms_nominal"]["validation"]}
    assert all(nominal[r["signal"]] > 3 * r["rms"] for r in summary["residual_rms"]["validation"])
    assert summary["records"][0]["notes"] is not None and "provenance" in summary
    report = (out / "report.md").read_text()
    assert "record1_signals.png" in report and (out / "record1_signals.png").stat().st_size > 0
    assert (out / "record1_spectra.png").exists() and not (out / "identify_checkpoint.json").exists()

    arm = load_arm(out / "identified.toml")  # the fitted arm, as every command loads it
    assert arm.links[1].EI == got["arm.links[2].EI"] and arm.payload.mass == got["arm.payload.mass"]
    assert arm.links[0].rigid and arm.links[1].segments == true.links[1].segments
    scenario = tmp_path / "sc.toml"
    scenario.write_text(
        f"[arm]\n{(out / 'identified.toml').read_text()}".replace("[[links]]", "[[arm.links]]")
        .replace("[payload]", "[arm.payload]")
        .replace("[sensors.", "[arm.sensors.")  # the fitted sensor models, which the arm loader skips
        + "\n[simulation]\nduration = 0.05\n"
    )
    ran = cli("simulate", scenario, "-o", tmp_path / "run.npz", "--quiet")
    assert ran.returncode == 0, ran.stderr
    modes = cli("modes", out / "identified.toml", "--count", "1")
    f_fitted = natural_modes(ArmModel.from_params(arm), count=1).frequencies_hz[0]
    assert modes.returncode == 0 and json.loads(modes.stdout)["frequencies_hz"][0] == pytest.approx(f_fitted, rel=1e-9)


def test_round_trip_two_flexible_links(tmp_path):
    true = two_flexible()
    sensors = {"root_moment_1": STRAIN_FILTER, "root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
    params = {
        "arm.links[1].EI": (0.5, 50.0),
        "arm.links[2].EI": (0.5, 50.0),
        "arm.links.damping": (0.01, 1.0),
        "arm.payload.mass": (0.01, 1.0),
    }
    config, _ = write_rig(tmp_path, true, off(true, ei=1.5, damping=2.0, mass=0.7), sensors=sensors, parameters=params)
    _, result, stats = fitted(config)
    got = dict(zip(result.keys, result.values, strict=True))
    assert result.status == "converged"
    assert got["arm.links[1].EI"] == pytest.approx(8.0, rel=0.01)
    assert got["arm.links[2].EI"] == pytest.approx(4.0, rel=0.01)
    assert got["arm.links.damping"] == pytest.approx(0.08, rel=0.1)
    assert got["arm.payload.mass"] == pytest.approx(0.12, rel=0.02)
    assert stats["residual_variance"] == pytest.approx(1.0, abs=0.1)


def test_modal_prefit_finds_the_true_arms_lowest_frequency(tmp_path):
    """EI four times too high: the record's free vibration sits at the true model's lowest locked-motor
    frequency, and the pre-fit's EI start lands within 10 % of the truth (payload mass right)."""
    true = rigid_flexible()
    config, _ = write_rig(tmp_path, true, off(true, ei=4.0), sensors=SENSORS, parameters=PARAMETERS)
    pre = modal_prefit(IdentifyProblem.from_spec(load_identify(config)))
    assert pre["applied"] and pre["segment"] == "motors at rest"
    f_true = natural_modes(ArmModel.from_params(true), count=1, motors="locked").frequencies_hz[0]
    f_start = natural_modes(ArmModel.from_params(off(true, ei=4.0)), count=1, motors="locked").frequencies_hz[0]
    assert pre["f_model_hz"] == pytest.approx(f_start, rel=1e-12)
    assert pre["f_measured_hz"] == pytest.approx(f_true, rel=0.03)
    assert 4.0 * 5.0 * pre["ei_factor"] == pytest.approx(5.0, rel=0.1)

    # encoders with 1e-4 rad of white noise: the motors still count as at rest, the same peak is found
    lines = (config.parent / "record.csv").read_text().splitlines()
    rng = np.random.default_rng(5)
    noisy = [lines[0]]
    for row in lines[1:]:
        cells = row.split(",")
        cells[1:3] = [repr(float(c) + rng.normal(0, 1e-4)) for c in cells[1:3]]
        noisy.append(",".join(cells))
    (config.parent / "record.csv").write_text("\n".join(noisy) + "\n")
    again = modal_prefit(IdentifyProblem.from_spec(load_identify(config)))
    assert again["applied"] and again["segment_s"][0] < 1.2
    assert again["f_measured_hz"] == pytest.approx(pre["f_measured_hz"], rel=0.01)


def test_payload_inertia_of_a_quasi_static_record_is_reported_unidentifiable(tmp_path):
    """Under gravity, a slow small move (the tip's angular acceleration below 0.1 rad/s^2): the payload
    inertia's torques are far below the noise, its relative standard error above MAX_RELATIVE_SE."""
    true = replace(rigid_flexible(), gravity=(0.0, -9.81))
    params = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0), "arm.payload.inertia": (1e-5, 0.1)}
    sensors = {"root_moment_2": STRAIN_FILTER, "deflection_2": SensorModel()}
    config, _ = write_rig(
        tmp_path / "rig", true, off(true, ei=1.3, mass=0.7), sensors=sensors, parameters=params,
        motion=moves(angles=(0.15, 0.0), t0=0.2, t1=2.8, lag=0.0),
    )  # fmt: skip
    out = tmp_path / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    assert "warning: arm.payload.inertia is unidentifiable" in done.stderr
    summary = json.loads((out / "fit.json").read_text())
    verdict = {p["key"]: p for p in summary["parameters"]}
    assert not verdict["arm.payload.inertia"]["identifiable"]
    assert verdict["arm.payload.inertia"]["relative_standard_error"] > MAX_RELATIVE_SE
    assert verdict["arm.links[2].EI"]["identifiable"] and verdict["arm.payload.mass"]["identifiable"]
    assert "**NO**" in (out / "report.md").read_text()
    assert "UNIDENTIFIABLE" in (out / "identified.toml").read_text()


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    folder = tmp_path_factory.mktemp("rig")
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        folder, true, off(true, ei=1.3), sensors=SENSORS, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.5,
        fit_window=(0.0, 1.0), validation_window=(1.0, 1.5),
    )  # fmt: skip
    return folder, config.read_text()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda s: s + "\n[fit]\nspeed = 3\n", "unknown key fit.speed"),
        (lambda s: s.replace('key = "arm.links[2].EI"', 'key = "arm.links[2].stiffness"'), "unknown link key 'stiffness'"),
        (lambda s: s.replace("validation_window = [1.0, 1.5]", "validation_window = [1.0, 4.0]"), "validation_window"),
        (lambda s: s.replace('file = "record.csv"', 'file = "missing.csv"'), "missing.csv"),
        (lambda s: s.replace('arm = "arm.toml"', 'arm = "nope.toml"'), "nope.toml"),
        (lambda s: s.replace("bounds = [0.5, 50.0]", "bounds = [10.0, 50.0]"), "outside its bounds"),
        (lambda s: s.replace("[sensors.tip_acceleration_y]", "[sensors.tip_speed]"), "unknown signal"),
    ],
)
def test_bad_configs_fail_with_one_line_and_write_nothing(rig, tmp_path, capsys, change, message):
    folder, text = rig
    config = folder / f"bad_{abs(hash(message))}.toml"
    config.write_text(change(text))
    out = tmp_path / "out"
    assert main(["identify", str(config), "-o", str(out)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flexarm identify: error:") and message in lines[0], lines
    assert not out.exists()


@pytest.mark.slow
def test_the_modal_prefit_saves_most_of_the_simulations_from_a_far_start(tmp_path):
    """EI four times, damping twice too high, mass 30 % low: with the pre-fit the fit takes under half the
    simulations it takes from the raw start (measured 28 against 81), and both reach the same optimum."""
    true = rigid_flexible()
    config, _ = write_rig(tmp_path, true, off(true, ei=4.0, damping=2.0, mass=0.7), sensors=SENSORS, parameters=PARAMETERS)
    problem = IdentifyProblem.from_spec(load_identify(config))
    with_prefit = fit(problem)
    plain = fit(IdentifyProblem.from_spec(replace(problem.spec, prefit="none")))
    assert with_prefit.prefit["applied"] and not plain.prefit["applied"]
    assert with_prefit.nfev < 0.5 * plain.nfev
    np.testing.assert_allclose(with_prefit.values, [5.0, 0.1, 0.15], rtol=0.01)


@pytest.mark.slow
def test_standard_errors_are_honest_over_twenty_seeded_records(tmp_path):
    """True errors within 3 standard errors in at least 18 of 20 trials, every parameter (fresh noise each).

    At 0.5 ms steps (measured: 20, 20, 20 of 20; error / standard error RMS 0.87, 1.01, 0.90).  At 1 ms
    the steps' own bias moves EI by +1.65 standard errors on average and only 18 of 20 stay inside
    (error / standard error RMS 1.86): the discretization check reports that shift (tested below).
    """
    true = rigid_flexible(segments=3)
    inside = np.zeros(3, dtype=int)
    for seed in range(20):
        config, _ = write_rig(
            tmp_path / f"t{seed}", true, off(true, ei=1.2, damping=1.5, mass=0.8), sensors=SENSORS, parameters=PARAMETERS,
            duration=1.5, fit_window=(0.0, 1.5), validation_window=(1.0, 1.5), seed=100 + seed, dt=5e-4,
        )  # fmt: skip
        _, result, stats = fitted(config)
        se = np.array([p["standard_error"] for p in stats["parameters"]])
        inside += np.abs(result.values - np.array([5.0, 0.1, 0.15])) <= 3 * se
    assert np.all(inside >= 18), inside


def test_example_makes_its_record_and_its_config_loads(tmp_path):
    example = Path(__file__).resolve().parents[1] / "examples" / "identify"
    done = subprocess.run([sys.executable, str(example / "make_records.py"), str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    (tmp_path / "identify.toml").write_text((example / "identify.toml").read_text())
    spec = load_identify(tmp_path / "identify.toml")
    assert [p.key for p in spec.parameters] == ["arm.links[2].EI", "arm.links.damping", "arm.payload.mass"]
    assert spec.records[0].record.motor_angles.shape == (3001, 2)


def test_nan_samples_are_left_out_and_the_fit_still_recovers_ei(rig, tmp_path):
    folder, text = rig
    lines = (folder / "record.csv").read_text().splitlines()
    column = lines[0].split(",").index("root_moment_2")
    for k in range(200, 260):  # a 60 ms dropout of the strain gauge
        cells = lines[1 + k].split(",")
        cells[column] = "nan"
        lines[1 + k] = ",".join(cells)
    (tmp_path / "record.csv").write_text("\n".join(lines) + "\n")
    (tmp_path / "arm.toml").write_text((folder / "arm.toml").read_text())
    (tmp_path / "identify.toml").write_text(text)
    clean = IdentifyProblem.from_spec(load_identify(folder / "identify.toml"))
    problem = IdentifyProblem.from_spec(load_identify(tmp_path / "identify.toml"))
    assert problem.n_residuals == clean.n_residuals - 60
    result = fit(problem)
    assert result.status == "converged" and result.values[0] == pytest.approx(5.0, rel=0.01)


def test_a_checkpoint_resumes_where_the_last_fit_stopped(rig, tmp_path):
    folder, _ = rig
    problem = IdentifyProblem.from_spec(replace(load_identify(folder / "identify.toml"), max_iterations=2))
    checkpoint = tmp_path / "checkpoint.json"
    first = fit(problem, checkpoint=checkpoint)
    assert first.status == "max_iterations" and first.n_iterations == 2 and checkpoint.exists()
    saved = json.loads(checkpoint.read_text())
    again = fit(IdentifyProblem.from_spec(replace(problem.spec, max_iterations=40)), checkpoint=checkpoint)
    assert again.cost_start == pytest.approx(saved["cost"], rel=1e-12)  # started from the best point so far
    assert again.nfev > saved["nfev"] and again.status == "converged"
    assert again.values[0] == pytest.approx(5.0, rel=0.01)


def test_sensor_gain_and_filter_cutoff_are_fitted_with_the_arm(tmp_path):
    """The strain gauge reads 1.1 times the moment through its 2 Hz filter; started at gain 1 and 3 Hz."""
    true = rigid_flexible(segments=3)
    sensors = {"root_moment_2": replace(STRAIN_FILTER, gain=1.1), "tip_acceleration_y": SensorModel()}
    params = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}
    config, _ = write_rig(
        tmp_path, true, off(true, ei=1.3), sensors=sensors, parameters=params,
        duration=2.0, fit_window=(0.0, 2.0), validation_window=(1.5, 2.0),
    )  # fmt: skip
    text = config.read_text().replace(
        "cutoff_hz = 2.0\n", "cutoff_hz = { start = 3.0, bounds = [0.5, 10.0] }\ngain = { bounds = [0.5, 2.0] }\n"
    )
    config.write_text(text)
    _, result, _ = fitted(config)
    got = dict(zip(result.keys, result.values, strict=True))
    assert result.status == "converged"
    assert got["sensors.root_moment_2.gain"] == pytest.approx(1.1, rel=0.01)
    assert got["sensors.root_moment_2.cutoff_hz"] == pytest.approx(2.0, rel=0.02)
    assert got["arm.links[2].EI"] == pytest.approx(5.0, rel=0.01) and got["arm.payload.mass"] == pytest.approx(0.15, rel=0.02)


def test_a_bias_window_removes_sensor_offsets_and_compares_like_with_like(tmp_path):
    """Under gravity the root moment and the tip's y are far from zero at rest; the sensors add offsets
    of 0.3 N m and 5 cm.  With bias_window = [0, 0.15] s both sides lose their mean there, and the fit
    recovers the arm; without it the offsets bias the fit."""
    true = replace(rigid_flexible(segments=3), gravity=(0.0, -9.81))
    sensors = {"root_moment_2": STRAIN_FILTER, "tip_y": SensorModel()}
    kw = {
        "sensors": sensors,
        "parameters": PARAMETERS,
        "duration": 2.0,
        "fit_window": (0.0, 2.0),
        "validation_window": (1.5, 2.0),
    }
    offsets = {"root_moment_2": 0.3, "tip_y": 0.05}
    config, _ = write_rig(
        tmp_path / "a", true, off(true, ei=1.3), offsets=offsets, record_extra="bias_window = [0.0, 0.15]", **kw
    )
    spec = load_identify(config)
    assert any("bias removed" in note for note in spec.records[0].record.notes)
    _, result, _ = fitted(config)
    error = np.abs(result.values / [5.0, 0.1, 0.15] - 1)
    assert np.all(error <= [0.01, 0.1, 0.02]), error
    biased, _ = write_rig(tmp_path / "b", true, off(true, ei=1.3), offsets=offsets, **kw)
    _, wrong, _ = fitted(biased)
    assert np.any(np.abs(wrong.values / [5.0, 0.1, 0.15] - 1) > [0.01, 0.1, 0.02]), wrong.values


def test_a_torque_driven_record_is_fitted_with_its_torques_applied(tmp_path):
    """inputs = "torques": the drives' recorded torques applied open loop reproduce the record (residual
    at the noise level at the true values) and the fit recovers EI and the payload mass."""
    true = rigid_flexible(segments=3)
    params = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}
    config, _ = write_rig(
        tmp_path, true, off(true, ei=1.3), sensors=SENSORS, parameters=params, duration=2.0, fit_window=(0.0, 1.5),
        validation_window=(1.5, 2.0), torques=True, record_extra='inputs = "torques"',
    )  # fmt: skip
    problem = IdentifyProblem.from_spec(load_identify(config))
    assert problem.spec.records[0].inputs == "torques"
    at_truth = problem.residuals_at(np.array([5.0, 0.15]))
    assert np.sqrt(np.mean(at_truth**2)) == pytest.approx(1.0, abs=0.1)
    result = fit(problem)
    assert result.values[0] == pytest.approx(5.0, rel=0.01) and result.values[1] == pytest.approx(0.15, rel=0.02)


def test_an_interrupted_fit_keeps_its_checkpoint_writes_nothing_else_and_resumes(rig, tmp_path, monkeypatch):
    import flexarm_pin.identify.problem as problem  # IdentifyProblem.runs calls its run_record
    from flexarm_pin.identify.outputs import CHECKPOINT, identify_to_dir

    folder, _ = rig
    spec = replace(load_identify(folder / "identify.toml"), workers=0)
    real, calls = problem.run_record, []

    def interrupted_at_the_sixth(*args, **kw):
        calls.append(1)
        if len(calls) == 6:
            raise KeyboardInterrupt
        return real(*args, **kw)

    monkeypatch.setattr(problem, "run_record", interrupted_at_the_sixth)
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        identify_to_dir(spec, out)
    assert sorted(p.name for p in out.iterdir()) == [CHECKPOINT]
    saved = json.loads((out / CHECKPOINT).read_text())
    monkeypatch.setattr(problem, "run_record", real)
    summary = identify_to_dir(spec, out)
    assert summary["fit"]["simulations"] > saved["nfev"] and summary["fit"]["cost_start"] == pytest.approx(saved["cost"])
    assert (out / "fit.json").exists() and not (out / CHECKPOINT).exists()


def test_the_discretization_check_predicts_how_far_the_fixed_steps_move_the_fit(tmp_path):
    """Its first-order shift of each parameter at 1 ms steps against the actual difference between
    the fits at 1 ms and at 0.25 ms steps of the same record, in standard errors."""
    from flexarm_pin.identify.fitting import discretization_check

    true = rigid_flexible(segments=3)
    kw = {
        "sensors": SENSORS,
        "parameters": PARAMETERS,
        "duration": 1.5,
        "fit_window": (0.0, 1.5),
        "validation_window": (1.0, 1.5),
    }
    coarse, _ = write_rig(tmp_path / "a", true, off(true, ei=1.2), dt=1e-3, **kw)
    fine, _ = write_rig(tmp_path / "b", true, off(true, ei=1.2), dt=2.5e-4, **kw)
    problem, result, stats = fitted(coarse)
    _, reference, _ = fitted(fine)
    check = discretization_check(problem, result, problem.runs(result.values))
    predicted = np.array([d["shift_over_se"] for d in check["parameters"]])
    se_z = np.array([p["relative_standard_error"] for p in stats["parameters"]])  # log-scale: SE of ln(value)
    actual = np.log(result.values / reference.values) / se_z
    assert abs(predicted[0]) > 1.0  # EI moves by more than a standard error at 1 ms on this rig
    np.testing.assert_allclose(predicted, actual, atol=0.25)


def test_the_parallel_jacobian_is_the_serial_one_and_matches_central_differences(tmp_path):
    from flexarm_pin.preshape.optimize import Evaluator

    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, off(true, ei=1.2), sensors=SENSORS, parameters=PARAMETERS, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0),
    )  # fmt: skip
    problem = IdentifyProblem.from_spec(load_identify(config))
    z = problem.z_start
    serial, parallel = Evaluator(problem, 0), Evaluator(problem, 2)
    try:
        jac = serial.jacobian(z)
        np.testing.assert_array_equal(parallel.jacobian(z), jac)  # the same runs in other processes
    finally:
        parallel.close()
    for j in range(len(z)):  # central differences, 100 times the step: O(h^2) accurate
        h = 100 * problem.fd_steps()[j] * np.eye(len(z))[j]
        central = (problem.evaluate(None, z + h) - problem.evaluate(None, z - h)) / (2 * h[j])
        np.testing.assert_allclose(jac[:, j], central, atol=2e-5 * np.max(np.abs(central)))  # measured: 2e-7 .. 5e-6


def test_a_record_with_missing_rows_is_resampled_said_so_and_still_fits(rig, tmp_path):
    folder, text = rig
    lines = (folder / "record.csv").read_text().splitlines()
    kept = [lines[0]] + [row for k, row in enumerate(lines[1:]) if k % 3 != 1]  # every third sample lost
    (tmp_path / "record.csv").write_text("\n".join(kept) + "\n")
    (tmp_path / "arm.toml").write_text((folder / "arm.toml").read_text())
    (tmp_path / "identify.toml").write_text(text.replace('file = "record.csv"', 'file = "record.csv"\nrate_hz = 1000'))
    spec = load_identify(tmp_path / "identify.toml")
    assert any("resampled" in note for note in spec.records[0].record.notes), spec.records[0].record.notes
    result = fit(IdentifyProblem.from_spec(spec))
    assert result.status == "converged" and result.values[0] == pytest.approx(5.0, rel=0.01)
