"""Prediction of a new record (``flexarm predict``) against ``flexarm simulate`` plus the sensor model; the
identified sensors in identified.toml; tip_angle_<i> against the chain's geometry; exported runs with
instruments read as records and their sensor columns fitted."""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from identify_rigs import STRAIN_FILTER, moves, rigid_flexible, write_rig

from flexarm_pin.config.files import arm_to_toml, load_arm
from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import fit
from flexarm_pin.identify.problem import IdentifyProblem, signal_of
from flexarm_pin.identify.records import load_record
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.synthetic import synthetic_record, write_record
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.prescribed import PrescribedMotion
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import Fixed

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}


def cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def identified(tmp_path_factory):
    """A fit of EI and the gauge's gain (it reads 1.1 times the moment, in rad) on a 1 s record."""
    folder = tmp_path_factory.mktemp("predict")
    true = rigid_flexible(segments=3)
    sensors = {"root_moment_2": SensorModel(gain=1.1, filter_order=2, cutoff_hz=2.0), "tip_acceleration_y": SensorModel()}
    config, _ = write_rig(
        folder / "rig", true, true, sensors=sensors, parameters={"arm.links[2].EI": (0.5, 50.0)}, duration=1.0,
        fit_window=(0.0, 1.0), validation_window=(0.5, 1.0), extra='[fit]\nprefit = "none"',
    )  # fmt: skip
    text = config.read_text().replace("cutoff_hz = 2.0\n", 'cutoff_hz = 2.0\ngain = { bounds = [0.5, 2.0] }\nunit = "rad"\n')
    config.write_text(text)
    out = folder / "out"
    done = cli("identify", config, "-o", out, "--quiet")
    assert done.returncode == 0, done.stderr
    header, rows, _ = synthetic_record(
        true, moves(angles=(0.3, 0.4), t0=0.1, t1=0.6), duration=0.8, sensors=sensors, noise=0.01, seed=7
    )
    write_record(folder / "held.csv", header, rows)
    return folder, out


def test_identified_toml_carries_the_fitted_sensors_every_command_still_loads_it(identified):
    folder, out = identified
    fitted = {p["key"]: p["value"] for p in json.loads((out / "fit.json").read_text())["parameters"]}
    tables = tomllib.loads((out / "identified.toml").read_text())["sensors"]
    gauge = tables["root_moment_2"]
    assert gauge["kind"] == "sensor_model" and gauge["gain"] == fitted["sensors.root_moment_2.gain"]
    assert gauge["gain"] == pytest.approx(1.1, rel=0.02) and gauge["unit"] == "rad"
    assert (gauge["filter_order"], gauge["cutoff_hz"]) == (2, 2.0) and tables["tip_acceleration_y"]["unit"] == "m/s^2"
    assert load_arm(out / "identified.toml").sensors == ()  # the arm loader skips sensor models
    assert cli("modes", out / "identified.toml", "--count", "1").returncode == 0
    # identify reads them back: the fitted gain is the start of a refit from identified.toml
    again = (folder / "rig" / "identify.toml").read_text().replace('arm = "arm.toml"', f'arm = "{out / "identified.toml"}"')
    again = again.replace("gain = { bounds = [0.5, 2.0] }\n", "")
    (folder / "rig" / "again.toml").write_text(again)
    spec = load_identify(folder / "rig" / "again.toml")
    assert spec.sensors["root_moment_2"].gain == gauge["gain"] and spec.units["root_moment_2"] == "rad"


def test_predict_equals_simulate_plus_the_sensor_model(identified, tmp_path):
    """The held-out record's motor angles as a scenario's table, the identified arm, the fit's steps:
    flexarm simulate's run through the sensor model (computed here from identified.toml's numbers)
    equals flexarm predict's readings to 1e-12; the RMS errors sit at the record's 1 % noise."""
    folder, out = identified
    pred = tmp_path / "pred"
    done = cli("predict", out, folder / "held.csv", "-o", pred)
    assert done.returncode == 0, done.stderr
    assert "RMS error relative to the signal's RMS" in done.stdout
    got = np.loadtxt(pred / "predicted.csv", delimiter=",", skiprows=1)
    names = (pred / "predicted.csv").read_text().splitlines()[0].split(",")
    assert names == ["t", "root_moment_2", "tip_acceleration_y"]

    held = np.loadtxt(folder / "held.csv", delimiter=",", skiprows=1)
    np.savetxt(tmp_path / "angles.csv", held[:, :3], delimiter=",", header="t,theta_1,theta_2", comments="", fmt="%.17g")
    sim = json.loads((out / "fit.json").read_text())["simulation"]
    (tmp_path / "scenario.toml").write_text(
        f'arm = "{out / "identified.toml"}"\n[simulation]\nduration = 0.8\noutput_dt = 0.001\ntol = 0\n'
        f'dt = {sim["dt"]}\norder = {sim["order"]}\n[input]\nmotor_angles = "angles.csv"\n'
    )
    ran = cli("simulate", tmp_path / "scenario.toml", "-o", tmp_path / "run.npz", "--quiet")
    assert ran.returncode == 0, ran.stderr
    run = RunResult.load(tmp_path / "run.npz")
    tables = tomllib.loads((out / "identified.toml").read_text())["sensors"]
    for j, name in enumerate(names[1:], start=1):
        t = tables[name]
        model = SensorModel(t["gain"], t["bias"], t["filter_order"], t.get("cutoff_hz"), t["damping_ratio"])
        y = run.root_moment[:, 1] if name == "root_moment_2" else run.tip_acceleration[:, 1]
        np.testing.assert_allclose(got[:, j], model.apply(run.t, y), rtol=0, atol=1e-12 * np.max(np.abs(y)))
    np.testing.assert_array_equal(got[:, 0], run.t)

    summary = json.loads((pred / "prediction.json").read_text())
    for row in summary["signals"]:
        assert row["relative_rms_error"] == pytest.approx(0.01, rel=0.25), row  # the record's noise: 1 % of its RMS
        assert row["unit"] == {"root_moment_2": "rad", "tip_acceleration_y": "m/s^2"}[row["signal"]]
    assert (pred / "prediction_signals.png").stat().st_size > 0


def test_predict_refuses_a_folder_without_a_fit_and_a_record_without_its_signals(identified, tmp_path):
    folder, out = identified
    done = cli("predict", folder, folder / "held.csv", "-o", tmp_path / "a")
    assert done.returncode == 2 and "give the output directory of flexarm identify" in done.stderr
    assert not (tmp_path / "a").exists()
    (tmp_path / "bare.csv").write_text("t,theta_1,theta_2,tip_x\n0,0,0,0.8\n0.001,0,0,0.8\n0.002,0,0,0.8\n")
    done = cli("predict", out, tmp_path / "bare.csv", "-o", tmp_path / "b")
    assert done.returncode == 2 and "holds none of the identified signals" in done.stderr, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and not (tmp_path / "b").exists()


def test_tip_angle_is_the_link_end_slope_relative_to_its_hub():
    """Against the chain's geometry: the direction of link 2's last rod minus that of its first rod."""
    arm = ArmModel.from_params(rigid_flexible(segments=4))
    motion = moves(angles=(0.6, -0.5), t0=0.0, t1=0.3)
    prescribed = PrescribedMotion((0, 1), motion)
    run = simulate(arm, duration=0.3, output_dt=0.01, stepping=Fixed(1e-3), prescribed=prescribed)
    angle = signal_of(run, "tip_angle_2", motor_v=arm.motor_v)
    assert np.max(np.abs(angle)) > 1e-3  # the link bends
    for k in range(0, len(run.t), 5):
        nodes = arm.link_nodes(run.q[k])[1]
        first, last = nodes[1] - nodes[0], nodes[-1] - nodes[-2]
        slope = np.arctan2(last[1], last[0]) - np.arctan2(first[1], first[0])
        assert angle[k] == pytest.approx(np.angle(np.exp(1j * slope)), abs=1e-12)
    np.testing.assert_array_equal(signal_of(run, "tip_angle_1", motor_v=arm.motor_v), 0.0)  # a rigid link


def test_an_exported_run_with_instruments_is_a_record_and_its_sensor_columns_are_fitted(tmp_path):
    """flexarm export of a run with a strain gauge and an accelerometer: load_record reads it (unit suffixes
    dropped), and identify fits EI to the gauge's column (noise-free: EI to 1e-6 from 20 % off)."""
    true = rigid_flexible(segments=3)
    instruments = (
        '\n[sensors.gauge]\nkind = "strain_gauge"\nlink = 2\nposition = 0.05\nhalf_thickness = 0.0005\n'
        '[sensors.acc]\nkind = "accelerometer"\nlink = 2\nat = "tip"\n'
    )
    (tmp_path / "arm.toml").write_text(arm_to_toml(true) + instruments)
    t = np.arange(0, 1.0005, 1e-3)
    theta = np.array([moves()(x)[0] for x in t])
    np.savetxt(
        tmp_path / "angles.csv", np.column_stack([t, theta]), delimiter=",", header="t,theta_1,theta_2", comments="", fmt="%.17g"
    )
    (tmp_path / "scenario.toml").write_text(
        'arm = "arm.toml"\n[simulation]\nduration = 1.0\noutput_dt = 0.001\ntol = 0\ndt = 0.001\norder = 2\n'
        '[input]\nmotor_angles = "angles.csv"\n'
    )
    assert cli("simulate", "scenario.toml", "-o", "run.npz", "--quiet", cwd=tmp_path).returncode == 0
    done = cli("export", "run.npz", "-o", "run.csv", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert {"sensor_gauge_m_m", "sensor_acc_x_m_s2", "sensor_acc_y_m_s2"} <= set(header), header
    record = load_record(tmp_path / "run.csv", n_motors=2)
    assert {"sensor_gauge", "sensor_acc_x", "sensor_acc_y"} <= set(record.signals)

    start = (tmp_path / "arm.toml").read_text()
    assert start.count("EI = 5.0") == 1
    (tmp_path / "start.toml").write_text(start.replace("EI = 5.0", "EI = 6.0"))
    (tmp_path / "identify.toml").write_text(
        'arm = "start.toml"\nfit_window = [0.0, 1.0]\n[simulation]\ndt = 0.001\n[fit]\nprefit = "none"\nworkers = 0\n'
        '[[record]]\nfile = "run.csv"\n[sensors.sensor_gauge]\nnoise = 1e-6\nunit = "m/m"\n'
        '[sensors.sensor_acc_y]\nnoise = 0.01\n[[parameter]]\nkey = "arm.links[2].EI"\nbounds = [0.5, 50.0]\n'
    )
    result = fit(IdentifyProblem.from_spec(load_identify(tmp_path / "identify.toml")))
    assert result.status == "converged" and result.values[0] == pytest.approx(5.0, rel=1e-6)
