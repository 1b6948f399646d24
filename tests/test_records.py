"""Measured records: reading, checks (every bad input a one-line RecordError naming the file),
resampling of known sines, NaN gaps, bias removal, and an exported run read back as a record."""

from __future__ import annotations

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.identify.records import RecordError, load_record, window_slice

F = 3.0  # Hz, the test sine


def write(path, header, columns):
    np.savetxt(path, np.column_stack(columns), delimiter=",", header=",".join(header), comments="", fmt="%.17g")
    return path


def sine_record(path, t, **signals):
    names = ["t", "theta_1", "theta_2", *signals]
    return write(path, names, [t, 0.1 * t, -0.2 * t, *signals.values()])


def test_uniform_record_loads_as_given(tmp_path):
    t = np.arange(501) / 500.0
    path = sine_record(tmp_path / "run1.csv", t, root_moment_1=np.sin(2 * np.pi * F * t), tip_x=t**2)
    r = load_record(path, n_motors=2)
    assert r.name == "run1" and r.rate_hz == pytest.approx(500.0)
    np.testing.assert_array_equal(r.t, t)
    np.testing.assert_array_equal(r.motor_angles, np.column_stack([0.1 * t, -0.2 * t]))
    assert r.torques is None and set(r.signals) == {"root_moment_1", "tip_x"}
    assert r.notes == ()


def test_non_uniform_sine_resampled_to_the_rounded_rate(tmp_path):
    rng = np.random.default_rng(1)
    t = np.arange(3000) / 997.3 + rng.uniform(-1e-4, 1e-4, 3000)
    path = sine_record(tmp_path / "jitter.csv", t, root_moment_1=np.sin(2 * np.pi * F * t))
    r = load_record(path, n_motors=2)
    assert r.rate_hz == pytest.approx(1000.0)
    np.testing.assert_allclose(np.diff(r.t), 1e-3, rtol=0, atol=1e-12)
    assert any("resampled from 997" in n and "(non-uniform) to 1000 Hz" in n for n in r.notes)
    # linear interpolation of a sine: error below h^2 w^2 / 8 with h the largest step
    bound = (np.max(np.diff(t)) * 2 * np.pi * F) ** 2 / 8
    np.testing.assert_allclose(r.signals["root_moment_1"], np.sin(2 * np.pi * F * r.t), rtol=0, atol=bound)
    np.testing.assert_allclose(r.motor_angles[:, 1], -0.2 * r.t, rtol=0, atol=1e-12)


def test_half_rate_is_anti_aliased(tmp_path):
    t = np.arange(2001) / 1000.0
    slow, fast = np.sin(2 * np.pi * F * t), np.sin(2 * np.pi * 400.0 * t)  # 400 Hz: above the new Nyquist (250 Hz)
    y = slow + fast
    y[1000] = np.nan  # t = 1 s: bridged for the filter, NaN again within one new interval (2 ms)
    path = sine_record(tmp_path / "fast.csv", t, tip_x=y)
    r = load_record(path, n_motors=2, rate_hz=500.0)
    assert r.t.size == 1001 and r.rate_hz == pytest.approx(500.0)
    assert any("anti-aliased" in n for n in r.notes)
    got = r.signals["tip_x"]
    assert np.array_equal(np.flatnonzero(np.isnan(got)), [499, 500, 501])
    inner = np.r_[25:499, 502:976]  # away from the zero-phase filter's ends
    # without the low-pass, the 400 Hz sine would alias to 100 Hz at full amplitude
    np.testing.assert_allclose(got[inner], np.sin(2 * np.pi * F * r.t[inner]), rtol=0, atol=1e-3)


def test_signal_nans_stay_nan_and_rows_missing_make_a_gap(tmp_path):
    t = np.arange(1001) / 1000.0
    y = np.sin(2 * np.pi * F * t)
    y[100:103] = np.nan
    path = sine_record(tmp_path / "nan.csv", t, tip_y=y)
    r = load_record(path, n_motors=2)
    assert np.array_equal(np.flatnonzero(np.isnan(r.signals["tip_y"])), np.arange(100, 103))
    assert "3 NaN samples of tip_y left out" in r.notes
    # resampled to 2 kHz: the new points next to a NaN sample are NaN, the rest interpolated
    r2 = load_record(path, n_motors=2, rate_hz=2000.0)
    bad = np.isnan(r2.signals["tip_y"])
    assert np.array_equal(np.flatnonzero(bad), np.arange(199, 206))
    # 20 rows left out of the file: a gap of 21 ms, not bridged in the signals
    keep = np.ones(t.size, bool)
    keep[500:520] = False
    path = sine_record(tmp_path / "gap.csv", t[keep], tip_y=np.sin(2 * np.pi * F * t[keep]))
    r3 = load_record(path, n_motors=2, rate_hz=1000.0, max_input_gap_s=0.05)
    assert np.array_equal(np.flatnonzero(np.isnan(r3.signals["tip_y"])), np.arange(500, 520))
    assert np.all(np.isfinite(r3.motor_angles))  # the inputs bridge gaps up to max_input_gap_s


def test_input_nans_interpolated_up_to_the_gap_limit(tmp_path):
    t = np.arange(1001) / 1000.0
    theta = 0.5 * t
    theta[200:205] = np.nan  # bridged over 6 ms
    path = write(tmp_path / "angles.csv", ["t", "theta_1", "deflection_1"], [t, theta, t])
    r = load_record(path, n_motors=1, max_input_gap_s=0.01)
    np.testing.assert_allclose(r.motor_angles[:, 0], 0.5 * t, rtol=0, atol=1e-12)
    assert any("5 NaN samples of theta_1 interpolated" in n for n in r.notes)
    with pytest.raises(RecordError, match=r"angles\.csv: input theta_1 has no value over 0\.2-0\.204 s"):
        load_record(path, n_motors=1, max_input_gap_s=0.005)


def test_bias_removed_over_a_quiet_window(tmp_path):
    t = np.arange(1001) / 1000.0
    moment = np.where(t < 0.5, 0.0, np.sin(2 * np.pi * F * t)) - 0.012
    path = sine_record(tmp_path / "bias.csv", t, root_moment_1=moment, tip_x=np.full_like(t, 0.9))
    r = load_record(path, n_motors=2, bias_window=(0.0, 0.4), bias_signals=["root_moment_1"])
    np.testing.assert_allclose(r.signals["root_moment_1"], moment + 0.012, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(r.signals["tip_x"], 0.9)  # not named: untouched
    assert "bias removed over 0-0.4 s: root_moment_1 -0.012 N m" in r.notes
    everything = load_record(path, n_motors=2, bias_window=(0.0, 0.4))
    np.testing.assert_allclose(everything.signals["tip_x"], 0.0, atol=1e-15)


def test_window_slice_and_windows_not_covered(tmp_path):
    t = np.arange(501) / 100.0  # 0 .. 5 s
    path = sine_record(tmp_path / "run1.csv", t, tip_x=t)
    r = load_record(path, n_motors=2)
    sl = window_slice(r, (1.0, 2.0), what="fit window")
    assert r.t[sl][0] == pytest.approx(1.0) and r.t[sl][-1] == pytest.approx(2.0) and r.t[sl].size == 101
    with pytest.raises(RecordError, match=r"run1\.csv covers 0-5 s; the validation window 4-8 s is not covered"):
        window_slice(r, (4.0, 8.0), what="validation window")
    with pytest.raises(RecordError, match=r"run1\.csv covers 0-5 s; the bias window -1-0\.5 s is not covered"):
        load_record(path, n_motors=2, bias_window=(-1.0, 0.5))


GOOD = "t,theta_1,tip_x\n0,0,0\n0.1,0.1,0.2\n0.2,0.2,0.3\n"


@pytest.mark.parametrize(
    ("text", "n_motors", "problem"),
    [
        (None, 1, "cannot read record"),
        ("", 1, "is empty"),
        ("t,theta_1,tip_x\n", 1, "has a header but no rows"),
        ("t,theta_1,tip_x\n0,0,0\n0.1,abc,0.2\n", 1, "could not convert string to float: 'abc'"),
        ("t,theta_1,tip_x\n0,0,0\n0.1,0.1\n", 1, "every row needs 3 values"),
        ("time,theta_1,tip_x\n0,0,0\n0.1,0.1,0.2\n", 1, r"unknown columns \['time'\]"),
        ("theta_1,tip_x\n0,0\n0.1,0.2\n", 1, "has no time column t"),
        ("t,theta_1,tip_x\n0,0,0\n0.2,0.1,0.2\n0.1,0.2,0.3\n", 1, "t must increase, it goes from 0.2 s back to 0.1 s"),
        ("t,theta_1,tip_x\n0,0,0\n0.1,0.1,0.2\n0.1,0.2,0.3\n", 1, r"t repeats 0\.1 s"),
        ("t,theta_1,tip_x,strain_7\n0,0,0,1\n0.1,0.1,0.2,1\n", 1, r"unknown columns \['strain_7'\]"),
        (GOOD, 2, "motor angle columns theta_1: the arm has 2 motors"),
        ("t,theta_1,root_moment_3\n0,0,0\n0.1,0.1,0.2\n", 2, "column 'root_moment_3' names motor or link 3"),
        ("t,tip_x\n0,0\n0.1,0.2\n", 1, "has no inputs"),
        ("t,theta_1,tip_x\n0,0,inf\n0.1,0.1,0.2\n", 1, "holds infinite values"),
        ("t,theta_1,tip_x,tip_x_m\n0,0,0,0\n0.1,0.1,0.2,0\n", 1, "column 'tip_x' appears twice"),
    ],
    ids=lambda v: v if isinstance(v, str) and " " in v else None,
)
def test_bad_records_are_one_line_errors_naming_file_and_problem(tmp_path, text, n_motors, problem):
    path = tmp_path / "bad_rig.csv"
    if text is not None:
        path.write_text(text)
    with pytest.raises(RecordError, match=problem) as e:
        load_record(path, n_motors=n_motors)
    assert "bad_rig.csv" in str(e.value) and "\n" not in str(e.value)


def test_good_record_of_the_bad_cases_loads(tmp_path):
    path = tmp_path / "good.csv"
    path.write_text(GOOD.replace("0.2,0.3", ","))  # an empty cell: NaN, left out
    r = load_record(path, n_motors=1, max_input_gap_s=0.2)
    assert np.isnan(r.signals["tip_x"][2]) and r.motor_angles[2, 0] == pytest.approx(0.1)


@pytest.fixture(scope="module")
def exported_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("exported")
    t = np.linspace(0.0, 0.1, 11)
    write(d / "tau.csv", ["t", "tau_1", "tau_2"], [t, np.sin(20 * t), 0.2 * t])
    (d / "sc.toml").write_text(
        "[arm]\n[[arm.links]]\nsegments = 3\n[[arm.links]]\nsegments = 2\n"
        '[simulation]\nduration = 0.1\noutput_dt = 0.005\n[input]\ntorque_table = "tau.csv"\n'
    )
    assert main(["simulate", str(d / "sc.toml"), "-o", str(d / "run.npz"), "--quiet"]) == 0
    assert main(["export", str(d / "run.npz"), "-o", str(d / "run.csv")]) == 0
    return d


def test_exported_run_loads_as_a_record_with_the_bare_names(exported_run):
    r = load_record(exported_run / "run.csv", n_motors=2)
    names = {"root_moment_1", "root_moment_2", "deflection_1", "deflection_2", "drive_torque_1", "drive_torque_2"}
    assert set(r.signals) == names | {"tip_x", "tip_y", "tip_acceleration_x", "tip_acceleration_y"}
    with np.load(exported_run / "run.npz") as run:
        np.testing.assert_array_equal(r.t, run["t"])
        np.testing.assert_array_equal(r.torques, run["tau"])
        np.testing.assert_array_equal(r.signals["root_moment_2"], run["root_moment"][:, 1])
        np.testing.assert_array_equal(r.signals["tip_x"], run["ends"][:, -1, 0])
        np.testing.assert_array_equal(r.signals["tip_acceleration_y"], run["tip_acceleration"][:, 1])
    assert r.motor_angles is not None and r.motor_angles.shape == (r.t.size, 2)
    assert "read as an exported run (unit suffixes dropped)" in r.notes
    assert any(n.startswith("columns left out: dtheta_1_rad_s") and "end_1_x_m" in n for n in r.notes)
