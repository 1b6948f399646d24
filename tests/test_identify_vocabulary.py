"""What identify can fit beyond EI, damping and masses: a tilted base's gravity (magnitude or tilt, and
direction), the material damping viscous_modulus, and a sensor's delay.  Each is a round trip: a
record made by the model with known values (seeded white noise), the fit from a start away from them,
the truth within three of the fit's standard errors; and each key's bad forms are one-line errors."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

from flexarm_pin.config.arm_file import arm_to_toml
from flexarm_pin.identify.arm_keys import STANDARD_GRAVITY, gravity_from
from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import fit
from flexarm_pin.identify.parameters import arm_with
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.statistics import statistics

NO_PREFIT = '[fit]\nprefit = "none"'
# The fit's fixed step: at 1 ms (identify_rigs' default) the BDF2 error biases the tilt by 12 and EI by
# 20 of these fits' standard errors (measured; the tip acceleration is the most sensitive signal);
# at 0.25 ms the cost at the truth is within 1 of the adaptive run's (2.6e3 residuals)
DT = 2.5e-4


def fitted(config):
    problem = IdentifyProblem.from_spec(load_identify(config))
    result = fit(problem)
    stats = statistics(problem, result)
    got = dict(zip(result.keys, result.values, strict=True))
    errors = {p["key"]: p["standard_error"] for p in stats["parameters"]}
    return problem, result, got, errors


def within(got, errors, truth, *, n_se=3.0):
    for key, value in truth.items():
        assert abs(got[key] - value) < n_se * errors[key], (key, got[key], value, errors[key])


# ---------------------------------------------------------------- gravity of a tilted base
def test_gravity_from_magnitude_tilt_and_angle():
    assert gravity_from(None, {}) is None
    assert gravity_from((0.0, -1.0), {}) == (0.0, -1.0)
    gx, gy = gravity_from((0.0, -2.0), {"arm.gravity.angle": 0.0})
    assert (gx, gy) == pytest.approx((2.0, 0.0), abs=1e-15)  # the magnitude kept, turned to +x
    gx, gy = gravity_from((0.0, -2.0), {"arm.gravity.tilt": math.radians(0.4)})
    assert math.hypot(gx, gy) == pytest.approx(STANDARD_GRAVITY * math.sin(math.radians(0.4)), rel=1e-14)
    assert math.atan2(gy, gx) == pytest.approx(-math.pi / 2, rel=1e-14)  # the direction kept
    gx, gy = gravity_from(None, {"arm.gravity.magnitude": 0.5, "arm.gravity.angle": 1.0})
    assert (gx, gy) == pytest.approx((0.5 * math.cos(1.0), 0.5 * math.sin(1.0)), rel=1e-15)


def test_identify_recovers_a_base_tilt_and_its_direction(tmp_path):
    """A rigid-flexible rig on a base tilted by 0.05 rad, the in-plane gravity pointing at -1.2 rad: the
    fit from a tilt of 0.02 rad pointing at -0.6 rad recovers both within three standard errors."""
    tilt, angle = 0.05, -1.2
    g = STANDARD_GRAVITY * math.sin(tilt)
    true = replace(rigid_flexible(), gravity=(g * math.cos(angle), g * math.sin(angle)))
    g0 = STANDARD_GRAVITY * math.sin(0.02)
    start = replace(true, gravity=(g0 * math.cos(-0.6), g0 * math.sin(-0.6)))
    sensors = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
    params = {"arm.gravity.tilt": (0.001, 0.2), "arm.gravity.angle": (-3.0, 3.0)}
    config, _ = write_rig(tmp_path, true, start, sensors=sensors, parameters=params, extra=NO_PREFIT, dt=DT)
    problem, result, got, errors = fitted(config)
    assert problem.spec.parameters[0].start == pytest.approx(0.02, rel=1e-12)  # from the start arm's gravity
    assert problem.spec.parameters[1].start == pytest.approx(-0.6, rel=1e-12)
    assert result.status == "converged"
    within(got, errors, {"arm.gravity.tilt": tilt, "arm.gravity.angle": angle})
    assert errors["arm.gravity.tilt"] < 0.05 * tilt  # the check has teeth: the truth is pinned down
    identified = problem.arm_params(result.values)
    assert math.hypot(*identified.gravity) == pytest.approx(g, rel=0.05)


@pytest.mark.parametrize(
    ("key", "arm_gravity", "message"),
    [
        ("arm.gravity", (0.0, -0.1), "fitted as arm.gravity.magnitude"),
        ("arm.gravity.x", (0.0, -0.1), "fitted as arm.gravity.magnitude"),
        ("arm.gravity.tilt", None, "the start arm has no gravity to give its direction"),
        ("arm.gravity.angle", None, "give its start value"),
    ],
)
def test_bad_gravity_parameters_name_the_key(tmp_path, key, arm_gravity, message):
    true = replace(rigid_flexible(), gravity=arm_gravity)
    config, _ = write_rig(tmp_path, true, true, sensors={"tip_acceleration_y": SensorModel()}, parameters={key: (-1.0, 1.0)})
    with pytest.raises(ValueError, match=message) as e:
        load_identify(config)
    assert key in str(e.value) and "\n" not in str(e.value)


def test_gravity_magnitude_and_tilt_together_are_an_error(tmp_path):
    true = replace(rigid_flexible(), gravity=(0.0, -0.1))
    params = {"arm.gravity.magnitude": (0.01, 1.0), "arm.gravity.tilt": (0.001, 0.1)}
    config, _ = write_rig(tmp_path, true, true, sensors={"tip_acceleration_y": SensorModel()}, parameters=params)
    with pytest.raises(ValueError, match=r"give arm\.gravity\.magnitude or arm\.gravity\.tilt, not both"):
        load_identify(config)


# ---------------------------------------------------------------- material damping
J = 3.33e-11  # m^4, the paper's strip
Y = 1.5e11  # Pa: EI = 5.0 N m^2 (rigid_flexible's second link)


def material_arm_toml(arm, *, viscous_modulus: float) -> str:
    """The arm file of ``arm`` with link 2 given by youngs_modulus, second_moment and viscous_modulus."""
    text = arm_to_toml(arm)
    head, link2 = text.split("[[links]]")[0:2], text.split("[[links]]")[2]
    lines = [
        line
        for line in link2.splitlines()
        if not line.startswith(("EI =", "damping =", "damping_ratio ="))  # given below in the material form
    ]
    lines.insert(1, f"youngs_modulus = {Y!r}\nsecond_moment = {J!r}\nviscous_modulus = {viscous_modulus!r}")
    return "[[links]]".join([*head, "\n".join(lines) + "\n"])


def test_identify_recovers_a_viscous_modulus_and_it_holds_at_another_rod_count(tmp_path):
    """Link 2 of a rigid-flexible rig damped by C_v = 1e9 Pa s (c = C_v J / eta): the fit from C_v three
    times too high recovers it within three standard errors, and the identified arm at 8 rods has the
    damping C_v J / eta of 8 rods (the same loss C_v / Y per spring)."""
    cv = 1e9
    base = rigid_flexible(segments=4)
    true = replace(base, links=(base.links[0], replace(base.links[1], EI=Y * J, damping=cv * J / base.links[1].rod_length)))
    sensors = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
    config, _ = write_rig(
        tmp_path, true, true, sensors=sensors, parameters={"arm.links[2].viscous_modulus": (1e7, 1e11)}, extra=NO_PREFIT, dt=DT
    )
    (tmp_path / "arm.toml").write_text(material_arm_toml(true, viscous_modulus=3 * cv))
    problem, result, got, errors = fitted(config)
    assert problem.spec.parameters[0].start == pytest.approx(3 * cv, rel=1e-12)  # the arm file's value
    assert problem.arm_params([3 * cv]).links[1].damping == pytest.approx(3 * true.links[1].damping, rel=1e-12)
    assert result.status == "converged"
    within(got, errors, {"arm.links[2].viscous_modulus": cv})
    assert errors["arm.links[2].viscous_modulus"] < 0.2 * cv
    fitted_cv = got["arm.links[2].viscous_modulus"]
    finer = replace(true, links=(true.links[0], replace(true.links[1], segments=8)))
    at_8 = arm_with(finer, {"arm.links[2].viscous_modulus": fitted_cv}, second_moments=(None, J))
    assert at_8.links[1].damping == pytest.approx(fitted_cv * J / (0.5 / 8), rel=1e-12)


def test_viscous_modulus_needs_the_second_moment_in_the_arm_file(tmp_path):
    config, _ = write_rig(
        tmp_path, rigid_flexible(), rigid_flexible(), sensors={"tip_acceleration_y": SensorModel()},
        parameters={"arm.links[2].viscous_modulus": (1e7, 1e11)},
    )  # fmt: skip
    with pytest.raises(ValueError, match=r"viscous_modulus needs the link's second_moment in the arm file") as e:
        load_identify(config)
    assert "arm.links[2].viscous_modulus" in str(e.value)


# ---------------------------------------------------------------- a sensor's delay
def test_a_sensor_delay_shifts_the_reading_and_holds_the_start():
    t = np.arange(0.0, 2.0, 0.01)
    y = np.where(t < 0.5, 0.0, np.sin(2 * np.pi * (t - 0.5)) ** 2)  # at rest, then a smooth move
    late = SensorModel(delay=0.03).apply(t, y)
    expected = np.where(t - 0.03 < 0.5, 0.0, np.sin(2 * np.pi * (t - 0.03 - 0.5)) ** 2)
    assert np.max(np.abs(late - expected)) < 1e-4  # the cubic spline's error at 100 samples per period
    assert np.array_equal(SensorModel(delay=0.0).apply(t, y), y)
    with pytest.raises(ValueError, match="delay must be a finite number"):
        SensorModel(delay=float("nan"))


def test_identify_recovers_a_gauge_delay(tmp_path):
    """The root strain read 15 ms late behind its 2 Hz filter (the record's gauge lags its motor angles):
    the fit from no delay recovers it within three standard errors, with EI."""
    true = rigid_flexible()
    late = replace(STRAIN_FILTER, delay=0.015)
    sensors = {"root_moment_2": late, "tip_acceleration_y": SensorModel()}
    config, _ = write_rig(tmp_path, true, replace(true, links=(true.links[0], replace(true.links[1], EI=6.0))),
                          sensors=sensors, parameters={"arm.links[2].EI": (0.5, 50.0)}, extra=NO_PREFIT, dt=DT)  # fmt: skip
    text = config.read_text().replace(
        "[sensors.root_moment_2]\n", "[sensors.root_moment_2]\ndelay = { start = 0.0, bounds = [-0.05, 0.05] }\n"
    )
    config.write_text(text)
    problem, result, got, errors = fitted(config)
    assert "sensors.root_moment_2.delay" in problem.keys
    assert result.status == "converged"
    within(got, errors, {"sensors.root_moment_2.delay": 0.015, "arm.links[2].EI": 5.0})
    assert errors["sensors.root_moment_2.delay"] < 0.003
