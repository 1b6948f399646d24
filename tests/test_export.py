"""``flexarm export`` (.mat, .csv) and ``flexarm plot``: round trips of a run file and its figures."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.io import loadmat

from flexarm_pin.cli import main
from flexarm_pin.control.controllers import TorqueTable
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.report.export import csv_columns, read_arrays


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    t = np.linspace(0.0, 0.4, 41)
    TorqueTable(t, np.column_stack([np.sin(2 * np.pi * t), 0.3 * np.sin(2 * np.pi * t)])).to_csv(d / "tau.csv")
    (d / "sc.toml").write_text(
        "[arm]\n[[arm.links]]\nsegments = 4\n[[arm.links]]\nsegments = 3\n"
        '[simulation]\nduration = 0.4\noutput_dt = 0.01\n[input]\ntorque_table = "tau.csv"\n'
        '[disturbances]\nfriction = true\n[trajectory]\nkind = "linear"\n'
    )
    assert main(["simulate", str(d / "sc.toml"), "-o", str(d / "run.npz"), "--quiet"]) == 0
    return d / "run.npz"


def test_mat_file_holds_the_npz_arrays_under_their_names(run_file, tmp_path):
    assert main(["export", str(run_file), "-o", str(tmp_path / "run.mat")]) == 0
    mat = loadmat(tmp_path / "run.mat")
    with np.load(run_file) as npz:
        for name in ("t", "q", "v", "z", "tau", "ends", "ends_desired"):
            expected = npz[name]
            got = mat[name]
            if expected.ndim == 1:
                assert got.shape == (expected.size, 1)  # 1-D arrays as columns
            np.testing.assert_allclose(got.reshape(expected.shape), expected, rtol=0, atol=1e-12)
        assert str(mat["urdf"][0]) == str(npz["urdf"])
        assert str(mat["meta"][0]) == str(npz["meta"])


def test_csv_reads_back_with_units_in_its_header(run_file, tmp_path):
    assert main(["export", str(run_file), "-o", str(tmp_path / "run.csv")]) == 0
    text = (tmp_path / "run.csv").read_text()
    header = text.splitlines()[0].split(",")
    assert header[:3] == ["t_s", "theta_1_rad", "theta_2_rad"]
    assert {"dtheta_2_rad_s", "tau_1_Nm", "tau_f_2_Nm", "end_2_y_m", "end_desired_1_x_m"} <= set(header)
    table = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    with np.load(run_file) as npz:
        arm = ArmModel.from_urdf(str(npz["urdf"]))
        col = {name: table[:, j] for j, name in enumerate(header)}
        np.testing.assert_allclose(col["t_s"], npz["t"], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["theta_2_rad"], npz["q"][:, arm.motor_v[1]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["dtheta_1_rad_s"], npz["v"][:, arm.motor_v[0]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["tau_2_Nm"], npz["tau"][:, 1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["tau_f_1_Nm"], npz["z"][:, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["end_2_x_m"], npz["ends"][:, 1, 0], rtol=0, atol=1e-12)
        np.testing.assert_allclose(col["end_desired_2_y_m"], npz["ends_desired"][:, 1, 1], rtol=0, atol=1e-12)


def test_a_checked_runs_csv_ends_with_its_accuracy_estimate_and_still_reads_as_a_plain_table(run_file, tmp_path):
    """``flexarm simulate --check`` then ``flexarm export``: the CSV's first line stays the column names, the
    last column is ``accuracy_estimate_m``, the run meta's estimate on every row (17 digits: exactly), and
    the columns before it are the unchecked run's; numpy, the csv module and the record reader take it
    as it is (the record reader leaves the estimate out and says so)."""
    import csv
    import json

    from flexarm_pin.identify.records import load_record

    scenario = run_file.parent / "sc.toml"
    assert main(["simulate", str(scenario), "-o", str(tmp_path / "checked.npz"), "--quiet", "--check"]) == 0
    assert main(["export", str(tmp_path / "checked.npz"), "-o", str(tmp_path / "checked.csv")]) == 0
    assert main(["export", str(run_file), "-o", str(tmp_path / "plain.csv")]) == 0
    with np.load(tmp_path / "checked.npz") as npz:
        estimate = json.loads(str(npz["meta"]))["accuracy_estimate_m"]
    assert estimate > 0.0
    plain_header = (tmp_path / "plain.csv").read_text().splitlines()[0].split(",")
    with open(tmp_path / "checked.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == [*plain_header, "accuracy_estimate_m"] and "accuracy_estimate_m" not in plain_header
    assert all(len(row) == len(rows[0]) for row in rows) and len(rows) == 42  # 0.4 s at 10 ms, after the names
    named = np.genfromtxt(tmp_path / "checked.csv", delimiter=",", names=True)
    assert named.dtype.names[-1] == "accuracy_estimate_m" and np.all(named["accuracy_estimate_m"] == estimate)
    checked = np.loadtxt(tmp_path / "checked.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(checked[:, :-1], np.loadtxt(tmp_path / "plain.csv", delimiter=",", skiprows=1))
    record = load_record(tmp_path / "checked.csv", n_motors=2)
    assert any("columns left out" in note and "accuracy_estimate_m" in note for note in record.notes)


def test_csv_carries_further_signals_with_their_units(run_file):
    arrays = read_arrays(run_file)
    k = len(arrays["t"])
    arrays["root_moment"] = np.arange(2 * k, dtype=float).reshape(k, 2)
    arrays["tip_acceleration"] = -np.arange(2 * k, dtype=float).reshape(k, 2)
    names, table = csv_columns(arrays)
    np.testing.assert_array_equal(table[:, names.index("root_moment_2_Nm")], arrays["root_moment"][:, 1])
    np.testing.assert_array_equal(table[:, names.index("tip_acceleration_y_m_s2")], arrays["tip_acceleration"][:, 1])


@pytest.mark.parametrize("out", ["run.txt", "run.npz", "run"])
def test_export_refuses_other_extensions(run_file, tmp_path, out, capsys):
    assert main(["export", str(run_file), "-o", str(tmp_path / out)]) == 2
    assert ".mat or .csv" in capsys.readouterr().err
    assert not (tmp_path / out).exists()


def test_export_of_a_missing_run_is_one_line(tmp_path, capsys):
    assert main(["export", str(tmp_path / "none.npz"), "-o", str(tmp_path / "run.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "none.npz" in err[0]
    assert not list(tmp_path.iterdir())


def test_plot_writes_the_run_figures(run_file, tmp_path, capsys):
    out = tmp_path / "figures"
    assert main(["plot", str(run_file), "-o", str(out)]) == 0
    names = {"tip_path.png", "stroboscopic.png", "motor_angles.png", "deflections.png", "torques.png"}
    names |= {"drive_torque.png", "root_moment.png", "tip_acceleration.png", "root_strain.png"}  # one per signal
    assert {p.name for p in out.iterdir()} == names
    for name in names:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["plot", str(run_file), "-o", str(out / "tip_path.png")]) == 2  # a file, not a directory


def test_link_deflections_of_hand_bent_links():
    from flexarm_pin.report.run_figures import link_deflections, rigid_motor_angles

    arm = ArmModel.from_params(paper_arm(segments=4))  # rods of 0.125 m
    q = np.zeros(arm.nv)
    q[arm.motor_v] = [0.3, -0.5]
    alpha = 0.02
    q[arm.motor_v[0] + 2] = alpha  # link 1 bent at its second pseudo-joint: the last 2 rods turn by alpha
    q[arm.motor_v[1] + 3] = -alpha  # link 2 bent at its last pseudo-joint: the last rod turns by -alpha
    ends = arm.ends_trajectory(q[None])
    w = link_deflections(arm, q[None], ends)
    eta = 0.125
    np.testing.assert_allclose(w[0], [2 * eta * np.sin(alpha), -eta * np.sin(alpha)], rtol=1e-12)
    straight = np.zeros(arm.nv)
    straight[arm.motor_v] = [0.3, -0.5]
    ends_straight = arm.ends_trajectory(straight[None])
    np.testing.assert_allclose(link_deflections(arm, straight[None], ends_straight), 0.0, atol=1e-15)
    np.testing.assert_allclose(rigid_motor_angles(ends_straight), [[0.3, -0.5]], rtol=1e-12)


def test_csv_of_a_rig_run_holds_its_lab_signals(tmp_path):
    """A rig run (rigid link under gravity, torque-driven; a flexible link on prescribed angles):
    the CSV's signal columns are the run file's arrays, the rigid link's root moment NaN."""
    (tmp_path / "angles.csv").write_text("t,theta_2\n0,0\n0.1,0.05\n0.2,0.1\n")
    (tmp_path / "tau.csv").write_text("t,tau_1\n0,0.1\n0.2,0.1\n")
    (tmp_path / "sc.toml").write_text(
        "[arm]\ngravity = [0.0, -9.81]\n[[arm.links]]\nrigid = true\n[[arm.links]]\nsegments = 4\n"
        '[simulation]\nduration = 0.2\noutput_dt = 0.01\n[input]\nmotor_angles = "angles.csv"\ntorque_table = "tau.csv"\n'
    )
    assert main(["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 0
    assert main(["export", str(tmp_path / "run.npz"), "-o", str(tmp_path / "run.csv")]) == 0
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    table = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    col = {name: table[:, j] for j, name in enumerate(header)}
    with np.load(tmp_path / "run.npz") as npz:
        assert table.shape[0] == npz["t"].size == 21
        for key, stem, unit in (("drive_torque", "drive_torque", "Nm"), ("root_moment", "root_moment", "Nm"),
                                ("deflection", "deflection", "m")):  # fmt: skip
            for i in (1, 2):
                np.testing.assert_array_equal(col[f"{stem}_{i}_{unit}"], npz[key][:, i - 1])
        np.testing.assert_array_equal(col["tip_acceleration_x_m_s2"], npz["tip_acceleration"][:, 0])
        np.testing.assert_array_equal(col["tip_acceleration_y_m_s2"], npz["tip_acceleration"][:, 1])
        assert np.all(np.isnan(col["root_moment_1_Nm"])) and np.all(np.isfinite(col["root_moment_2_Nm"]))
        assert np.all(col["drive_torque_1_Nm"] == pytest.approx(0.1))  # the torque-driven motor: its table
        assert np.ptp(col["drive_torque_2_Nm"]) > 0  # the prescribed motor: the torque its drive needs
        np.testing.assert_allclose(col["theta_2_rad"], np.interp(npz["t"], [0, 0.2], [0, 0.1]), atol=1e-3)
