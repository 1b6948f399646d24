"""Study metrics over a run's signals (flexarm_pin.studies.sweep.signal_metrics): each function against a hand
computation, the parse errors, and a study's metrics against the same point simulated by ``flexarm simulate``."""

from __future__ import annotations

import csv
import json
import math
import subprocess
import sys

import numpy as np
import pytest

from flexarm_pin.simulation.results import RunResult
from flexarm_pin.studies import sweep
from flexarm_pin.studies.sweep.signal_metrics import MetricError, metric_values, parse_metric


def _synthetic_run() -> RunResult:
    """A run of made-up samples: two links, a two-axis accelerometer and a one-axis gauge."""
    rng = np.random.default_rng(7)
    k = 41
    t = np.linspace(0.0, 2.0, k)
    ends = rng.normal(size=(k, 2, 2))
    tail = 0.3 + 1e-3 * np.sin(40 * t)  # settles into +-1e-3 of 0.3 ...
    tail[:10] = np.linspace(1.0, 0.5, 10)  # ... after sample 9
    ends[:, -1, 0] = tail
    return RunResult(
        t=t,
        q=None,
        v=None,
        z=None,
        u=rng.normal(size=(k, 2)),
        ends=ends,
        urdf="",
        reach=1.0,
        drive_torque=rng.normal(size=(k, 2)),
        root_moment=rng.normal(size=(k, 2)),
        deflection=rng.normal(size=(k, 2)),
        tip_acceleration=rng.normal(size=(k, 2)),
        sensors={"tip_acc": rng.normal(size=(k, 2)), "root_strain": rng.normal(size=k)},
        meta={"sensor_axes": {"sensor_tip_acc": ["x", "y"]}},
        save_mode="signals",
    )


def _settling_time(t, s, band):
    """The plain loop: walk back from the end while the samples stay within the band of the last one."""
    k = len(s)
    while k > 0 and abs(s[k - 1] - s[-1]) <= band:
        k -= 1
    return t[k] if k < len(s) else t[-1]


def test_each_metric_against_a_hand_computation_on_a_synthetic_run():
    run = _synthetic_run()
    t = run.t
    acc_y = run.sensors["tip_acc"][:, 1]
    tail = [x for x, ti in zip(acc_y, t, strict=True) if ti >= 1.2]
    m2 = run.root_moment[:, 0]
    expected = {
        "residual_peak_to_peak(sensor_tip_acc_y, after=1.2)": max(tail) - min(tail),
        "peak(sensor_root_strain)": max(abs(x) for x in run.sensors["root_strain"]),
        "rms(root_moment_1)": math.sqrt(sum(x * x for x in m2) / len(m2)),
        "final(deflection_2)": run.deflection[-1, 1],
        "peak(drive_torque_2)": max(abs(x) for x in run.drive_torque[:, 1]),
        "final(tip_acceleration_x)": run.tip_acceleration[-1, 0],
        "final(tip_y)": run.ends[-1, 1, 1],
        "settling_time(tip_x, band=0.002)": _settling_time(t, run.ends[:, 1, 0], 0.002),
        "settling_time(tip_x, band=10)": t[0],  # never out of the band
    }
    got = metric_values(tuple(expected), run)
    assert got == pytest.approx(expected, rel=1e-14, abs=0)
    assert got["settling_time(tip_x, band=0.002)"] == t[10]  # the ramp's last sample is out, the tail in


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("peek(tip_x)", "unknown function 'peek'"),
        ("peak(tip_z)", "unknown signal 'tip_z'"),
        ("peak(root_moment)", "unknown signal 'root_moment'"),
        ("peak(tip_x, after=1)", "unknown argument 'after' of peak"),
        ("residual_peak_to_peak(tip_x)", "residual_peak_to_peak needs after=..."),
        ("settling_time(tip_x, band=-1)", "band must be a positive number"),
        ("settling_time(tip_x, band='a')", "band must be a number"),
        ("peak(tip_x", "malformed"),
        ("__import__('os')", "unknown function '__import__'"),
        ("peak(tip_x, tip_y)", "give one signal name"),
    ],
)
def test_a_bad_metric_is_a_one_line_error_naming_it(text, message):
    with pytest.raises(MetricError) as e:
        parse_metric(text)
    assert str(e.value).startswith(f"metric {text!r}: ") and message in str(e.value) and "\n" not in str(e.value)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("peak(root_moment_3)", "the run has root_moment_1 to root_moment_2"),
        ("peak(sensor_gauge)", "the run has no sensor 'gauge' (sensors: sensor_tip_acc, sensor_root_strain)"),
        ("peak(sensor_tip_acc)", "sensor_tip_acc has axes; name one, e.g. sensor_tip_acc_x"),
        ("peak(sensor_tip_acc_z)", "sensor_tip_acc has axes x, y"),
        ("residual_peak_to_peak(tip_x, after=3)", "no sample at t >= 3 s (the run ends at 2 s)"),
    ],
)
def test_a_metric_naming_what_the_run_lacks_is_one_line(text, message):
    with pytest.raises(MetricError) as e:
        metric_values((text,), _synthetic_run())
    assert str(e.value) == f"metric {text!r}: {message}"


SCENARIO = """[arm]
gravity = [0.0, -9.81]
[[arm.links]]
segments = 5
[[arm.links]]
segments = 5
[arm.sensors.tip_acc]
kind = "accelerometer"
link = 2
at = "tip"
[arm.sensors.root_strain]
kind = "strain_gauge"
link = 1
position = 0.05
half_thickness = 0.001
[simulation]
duration = 0.3
output_dt = 0.005
"""
METRICS = [
    "residual_peak_to_peak(sensor_tip_acc_y, after=0.2)",
    "peak(sensor_root_strain)",
    "rms(root_moment_1)",
    "final(deflection_2)",
    "settling_time(tip_x, band=0.002)",
]


def test_a_study_s_metrics_equal_those_of_the_point_simulated_alone(tmp_path):
    (tmp_path / "sc.toml").write_text(SCENARIO)
    quoted = ", ".join(f'"{m}"' for m in METRICS)
    (tmp_path / "study.toml").write_text(
        f'[study]\nscenario = "sc.toml"\nmetrics = [{quoted}]\n[parameters]\n"simulation.duration" = [0.3]\n'
    )
    report = sweep.run_study(sweep.load_study(tmp_path / "study.toml"), tmp_path / "out", workers=1)
    with open(report.table) as f:
        (row,) = list(csv.DictReader(f))
    assert row["status"] == "ok", row["error"]
    assert json.loads((tmp_path / "out" / "study.json").read_text())["metrics"] == METRICS

    res = subprocess.run(
        [sys.executable, "-m", "flexarm_pin.cli", "simulate", "sc.toml", "-o", "run.npz", "--quiet"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    run = RunResult.load(tmp_path / "run.npz")
    t, acc_y = run.t, run.sensors["tip_acc"][:, run.meta["sensor_axes"]["sensor_tip_acc"].index("y")]
    tip_x = run.ends[:, -1, 0]
    expected = [
        np.ptp(acc_y[t >= 0.2]),
        np.max(np.abs(run.sensors["root_strain"])),
        np.sqrt(np.mean(run.root_moment[:, 0] ** 2)),
        run.deflection[-1, 1],
        _settling_time(t, tip_x, 0.002),
    ]
    assert np.ptp(acc_y[t >= 0.2]) > 0 and np.ptp(tip_x) > 0.002  # the arm moves: the metrics are not trivial
    for name, value in zip(METRICS, expected, strict=True):
        assert float(row[name]) == pytest.approx(value, rel=1e-12, abs=0), name


def test_study_metrics_errors_name_the_metric_or_the_key(tmp_path):
    (tmp_path / "sc.toml").write_text(SCENARIO)

    def study(text):
        (tmp_path / "s.toml").write_text(f'[study]\nscenario = "sc.toml"\n{text}\n[parameters]\n"simulation.duration" = [0.3]\n')
        return sweep.load_study(tmp_path / "s.toml")

    with pytest.raises(ValueError, match=r"^metric 'rms\(tip_q\)': unknown signal 'tip_q'"):
        study('metrics = ["rms(tip_q)"]')
    with pytest.raises(ValueError, match=r"^study.metrics must be a list of strings"):
        study('metrics = "rms(tip_x)"')
    with pytest.raises(ValueError, match=r"^study.metrics needs run = 'simulate'"):
        sweep.study_from_dict({"study": {"run": "paper", "metrics": []}, "parameters": {"control.kp[1]": [1.0]}}, tmp_path)
    with pytest.raises(ValueError, match=r"^unknown key initial.q \(allowed: equilibrium, rates, theta\)$"):
        study("[base.initial]\nq = 0.1")
    with pytest.raises(ValueError, match=r"^parameters.initial.theta: not supported in studies with run = 'paper'"):
        sweep.study_from_dict({"study": {"run": "paper"}, "parameters": {"initial.theta": [0.1]}}, tmp_path)
    # with metrics a point is another point (its record holds other figures); without, the same as before
    plain, with_metrics = study(""), study('metrics = ["peak(tip_x)"]')
    assert plain.points()[0].key != with_metrics.points()[0].key
    assert plain.points()[0].key == sweep.resolve("simulate", sweep.apply_values(plain.base, {"simulation.duration": 0.3})).key
