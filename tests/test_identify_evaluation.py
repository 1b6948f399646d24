"""The fit's evaluator against the plain forward differences, and the multi-start on workers against serial starts."""

from __future__ import annotations

import numpy as np
from identify_rigs import STRAIN_FILTER, off, rigid_flexible, write_rig

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.evaluation import IdentifyEvaluator
from flexarm_pin.identify.fitting import fit_starts
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.preshape.common import Evaluator

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
SENSOR_KEYS = (
    "gain = { start = 1.1, bounds = [0.5, 2.0] }\n"
    "bias = { start = 0.01, bounds = [-1.0, 1.0] }\n"
    "delay = { start = 0.004, bounds = [-0.05, 0.05] }\n"
)


def _problem(tmp_path, *, parameters, extra="", sensor_keys="", duration=0.6):
    true = rigid_flexible(segments=3)
    config, _ = write_rig(
        tmp_path, true, off(true, ei=1.3, mass=0.8), sensors=SENSORS, parameters=parameters, duration=duration,
        fit_window=(0.0, duration), validation_window=(duration / 2, duration), extra=extra,
    )  # fmt: skip
    if sensor_keys:
        text = config.read_text().replace("[sensors.root_moment_2]\n", "[sensors.root_moment_2]\n" + sensor_keys)
        config.write_text(text)
    return IdentifyProblem.from_spec(load_identify(config))


RUNS = {"count": 0}


class _Counting(IdentifyProblem):
    """The problem, counting its simulations (``runs``) in RUNS."""

    def runs(self, values, **kw):
        RUNS["count"] += 1
        return super().runs(values, **kw)


def test_sensor_columns_come_from_the_base_runs_and_equal_the_plain_forward_differences(tmp_path):
    """EI and the payload mass with a gauge's gain, bias and delay: the Jacobian equals the plain one (every
    column a full evaluation) to the last bit, with two simulations for the two arm columns, none for the sensor's."""
    parameters = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}
    base = _problem(tmp_path, parameters=parameters, sensor_keys=SENSOR_KEYS)
    problem = _Counting(base.spec, base.sigma, base.noise_source, base.noise_sources)
    assert problem.keys[2:] == ["sensors.root_moment_2.gain", "sensors.root_moment_2.bias", "sensors.root_moment_2.delay"]
    z = problem.z_start + np.array([0.01, -0.02, 0.03, 0.0, 0.001])
    plain = Evaluator(problem, 0).jacobian(z)
    evaluator = IdentifyEvaluator(problem, 0)
    RUNS["count"] = 0
    J = evaluator.jacobian(z)
    assert RUNS["count"] == 3 and evaluator.jacobian_simulations == 2  # the base point and the two arm columns
    np.testing.assert_array_equal(J, plain)
    assert np.all(np.abs(J[:, 2:]).max(axis=0) > 0)  # the sensor columns are not empty
    RUNS["count"] = 0
    np.testing.assert_array_equal(evaluator.jacobian(z), plain)  # the base point's runs kept
    assert RUNS["count"] == 2  # the arm columns' only


def test_sensor_columns_on_workers_equal_the_serial_ones(tmp_path):
    parameters = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}
    problem = _problem(tmp_path, parameters=parameters, sensor_keys=SENSOR_KEYS)
    z = problem.z_start
    serial = IdentifyEvaluator(problem, 0).jacobian(z)
    evaluator = IdentifyEvaluator(problem, 2)
    try:
        np.testing.assert_array_equal(evaluator.jacobian(z), serial)
    finally:
        evaluator.close()


def test_multistart_on_two_workers_finds_the_minima_of_one(tmp_path):
    """Four starts (the config's and three Latin-hypercube points) of EI and the payload mass on a 1 s
    record: the same fits, to the last bit, with one worker (every start in turn, here) and with two
    (the other starts on two processes); the starts are reported in order as they end."""
    parameters = {"arm.links[2].EI": (0.5, 50.0), "arm.payload.mass": (0.01, 1.0)}
    out = {}
    for workers in (1, 2):
        problem = _problem(
            tmp_path / str(workers), parameters=parameters, duration=1.0,
            extra=f'[fit]\nstarts = 4\nseed = 5\nworkers = {workers}\nprefit = "none"',
        )  # fmt: skip
        ended: list[int] = []
        result, summary = fit_starts(problem, on_start=lambda k, r, ended=ended: ended.append(k))
        assert summary is not None and summary["workers"] == workers and ended == [2, 3, 4]
        out[workers] = (result, summary)
    (r1, s1), (r2, s2) = out[1], out[2]
    assert [r["start"] for r in s1["runs"]] == [1, 2, 3, 4]
    for a, b in zip(s1["runs"], s2["runs"], strict=True):
        assert a["start_values"] == b["start_values"] and a["values"] == b["values"] and a["cost"] == b["cost"]
        assert a["simulations"] == b["simulations"]
    assert s1["minima"] == s2["minima"] and s1["best_two_indistinguishable"] == s2["best_two_indistinguishable"]
    np.testing.assert_array_equal(r1.values, r2.values)
    np.testing.assert_array_equal(r1.jacobian, r2.jacobian)
    best = s1["minima"][0]["values"]
    assert abs(best[0] / 5.0 - 1) < 0.01 and abs(best[1] / 0.15 - 1) < 0.02  # the truth: EI 5, mass 0.15
