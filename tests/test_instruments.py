"""Named instruments of an arm file's [sensors] (accelerometers, strain gauges, encoders) against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flexarm_pin.config.files import arm_from_dict, arm_to_toml, with_segments
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.sensors import instrument_signals
from flexarm_pin.model.statics import static_equilibrium
from flexarm_pin.report.export import csv_columns, read_arrays
from flexarm_pin.simulation.results import SAVE_MODES, RunResult

G = 9.81


def _arm(links, sensors, *, gravity=(0.0, -G), payload=None) -> ArmModel:
    d = {"links": links, "gravity": list(gravity), "sensors": sensors}
    if payload is not None:
        d["payload"] = payload
    return ArmModel.from_params(arm_from_dict(d))


def _body_angles(q: np.ndarray) -> np.ndarray:
    return np.cumsum(q, axis=-1)


@pytest.mark.parametrize("hanging", [False, True])
def test_tip_accelerometer_at_rest_reads_plus_g_upward(hanging):
    """At rest a - g = -g = +9.81 along world +y, projected on the tip rod's axes."""
    arm = _arm(
        [{"segments": 6}, {"segments": 5}],
        {
            "tip": {"kind": "accelerometer", "link": 2, "at": "tip"},
            "mid": {"kind": "accelerometer", "link": 1, "position": 0.4, "offset": 0.01},
        },
    )
    rng = np.random.default_rng(3)
    q = np.zeros((4, arm.nv))
    q[:, arm.motor_v[0]] = -math.pi / 2 if hanging else 0.0
    q[1:] += 0.05 * rng.standard_normal((3, arm.nv))  # bent shapes, held still
    zeros = np.zeros_like(q)
    readings = instrument_signals(arm, q, zeros, zeros)
    mid_rod = int(0.4 // (0.5 / 6)) + 1  # link 1 (0.5 m, 6 rods): 0.4 m is on rod 5, turned by joints 0 .. 4
    for name, joint in (("tip", arm.nv - 1), ("mid", mid_rod - 1)):  # the tip rod follows every joint
        phi = _body_angles(q)[:, joint]
        expected = np.stack([G * np.sin(phi), G * np.cos(phi)], axis=1)  # (0, g) . (e_x, e_y)
        np.testing.assert_allclose(readings[name], expected, rtol=0, atol=1e-9 * G)
    if hanging:
        np.testing.assert_allclose(readings["tip"][0], [-G, 0.0], atol=1e-9 * G)


def test_hanging_arm_simulated_at_rest_reads_plus_g():
    """The same through a run: a straight hanging arm left alone stays put and its tip reads -g."""
    from flexarm_pin.simulation.integrate import simulate

    arm = _arm([{"segments": 4}], {"acc": {"kind": "accelerometer", "link": 1, "at": "tip"}})
    q0 = np.zeros(arm.nv)
    q0[0] = -math.pi / 2
    run = simulate(arm, duration=0.02, q0=q0, output_dt=0.01)
    np.testing.assert_allclose(run.sensors["acc"], np.tile([-G, 0.0], (len(run.t), 1)), atol=1e-9 * G)


def _rotation(t):
    theta = 0.4 * np.sin(3.0 * t) + 0.2 * t**2
    w = 1.2 * np.cos(3.0 * t) + 0.4 * t
    alpha = -3.6 * np.sin(3.0 * t) + 0.4
    return theta, w, alpha


@pytest.mark.parametrize("link", [{"rigid": True, "length": 0.8}, {"length": 0.8, "segments": 7, "EI": 1e4}])
def test_accelerometer_in_rigid_rotation_reads_centripetal_tangential_and_gravity(link):
    """theta(t) prescribed on a rigid (or straight stiff) link: a point at (r, d) of the rod reads, in the
    rod's axes, (-r w^2 - d alpha, r alpha - d w^2) minus gravity projected on them."""
    r, d = 0.53, 0.021
    arm = _arm(
        [link],
        {
            "acc": {"kind": "accelerometer", "link": 1, "position": r, "offset": d},
            "ay": {"kind": "accelerometer", "link": 1, "at": "tip", "axes": ["y"]},
        },
    )
    t = np.linspace(0.0, 2.0, 41)
    theta, w, alpha = _rotation(t)
    q, v, a = (np.zeros((t.size, arm.nv)) for _ in range(3))
    q[:, 0], v[:, 0], a[:, 0] = theta, w, alpha
    k = t.size
    run = RunResult.from_samples(arm, t, q, v, np.zeros((k, 1)), np.zeros((k, 1)), a=a)
    g_x, g_y = -G * np.sin(theta), -G * np.cos(theta)  # (0, -g) on the rod's axes
    expected = np.stack([-r * w**2 - d * alpha - g_x, r * alpha - d * w**2 - g_y], axis=1)
    np.testing.assert_allclose(run.sensors["acc"], expected, rtol=1e-6, atol=1e-9)
    assert run.sensors["ay"].shape == (k, 1)
    np.testing.assert_allclose(run.sensors["ay"][:, 0], 0.8 * alpha - g_y, rtol=1e-6, atol=1e-9)
    assert run.meta["units"]["sensor_acc"] == "m/s^2" and run.meta["sensor_axes"]["sensor_ay"] == ["y"]


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
def test_strain_gauge_on_a_cantilever_reads_beam_theory(discretization):
    """A horizontal cantilever, motor locked, under its own weight and a tip mass: M(x) = -(w (L-x)^2 / 2
    + P (L-x)) (clockwise), eps = M c / EI at 0, 25 % and 50 % of L, within 0.5 %."""
    length, mass, tip_mass, ei, c = 1.0, 0.6, 0.3, 2.0e3, 0.002
    stations = (0.0, 0.25, 0.5)
    gauges = {
        f"g{i}": {"kind": "strain_gauge", "link": 1, "position": s * length, "half_thickness": c} for i, s in enumerate(stations)
    }
    link = {"length": length, "mass": mass, "EI": ei, "segments": 40, "discretization": discretization, "hub_mass": 0.0}
    arm = _arm([link], gauges, payload={"mass": tip_mass, "inertia": 0.0})
    eq = static_equilibrium(arm, motors="locked", q0=np.zeros(arm.nv))
    readings = instrument_signals(arm, eq.q[None], np.zeros((1, arm.nv)), np.zeros((1, arm.nv)))
    for i, s in enumerate(stations):
        x = s * length
        moment = -(mass * G / length * (length - x) ** 2 / 2 + tip_mass * G * (length - x))
        assert readings[f"g{i}"][0] == pytest.approx(moment * c / ei, rel=5e-3)


def test_encoder_quantizes_down_to_its_counts():
    counts = 1000
    arm = _arm(
        [{"segments": 2}],
        {"enc": {"kind": "encoder", "motor": 1, "counts_per_rev": counts}, "raw": {"kind": "encoder", "motor": 1}},
    )
    theta = np.array([0.0031, -0.0031, 1.2345, -2.5, 0.00627])
    q = np.zeros((theta.size, arm.nv))
    q[:, 0] = theta
    readings = instrument_signals(arm, q, q * 0, q * 0)
    step = 2 * math.pi / counts
    np.testing.assert_array_equal(readings["raw"], theta)
    expected = np.array([0, -1, 196, -398, 0]) * step  # floor(theta / step), for either sign
    np.testing.assert_allclose(readings["enc"], expected, rtol=0, atol=1e-15)
    assert np.all((readings["enc"] <= theta) & (theta < readings["enc"] + step))


@pytest.mark.parametrize("mode", SAVE_MODES)
def test_sensors_are_saved_exported_and_drawn_in_every_save_mode(tmp_path, mode):
    from flexarm_pin.report.run_figures import signal_series

    arm = _arm(
        [{"segments": 3}],
        {
            "tip_acc": {"kind": "accelerometer", "link": 1, "at": "tip"},
            "root": {"kind": "strain_gauge", "link": 1, "position": 0.0, "half_thickness": 0.001},
            "enc": {"kind": "encoder", "motor": 1, "counts_per_rev": 4096},
        },
    )
    t = np.linspace(0, 1, 5)
    q = 0.1 * np.outer(np.sin(t), np.ones(arm.nv))
    z = np.zeros((t.size, 1))
    run = RunResult.from_samples(arm, t, q, q, z, z, a=q)
    run.save(tmp_path / "run.npz", mode=mode)
    back = RunResult.load(tmp_path / "run.npz")
    assert set(back.sensors) == {"tip_acc", "root", "enc"}
    for name, x in run.sensors.items():
        np.testing.assert_array_equal(back.sensors[name], x)
    arrays = read_arrays(tmp_path / "run.npz")
    names, table = csv_columns(arrays)
    for column in ("sensor_tip_acc_x_m_s2", "sensor_tip_acc_y_m_s2", "sensor_root_m_m", "sensor_enc_rad"):
        assert column in names
    np.testing.assert_array_equal(table[:, names.index("sensor_tip_acc_y_m_s2")], run.sensors["tip_acc"][:, 1])
    series = signal_series(back, {k: v for k, v in arrays.items() if k not in ("meta", "urdf")})
    assert {"sensor_tip_acc", "sensor_root", "sensor_enc"} <= set(series)
    assert back.meta["units"]["sensor_root"] == "m/m"


def test_sensors_round_trip_through_the_arm_file():
    d = {
        "links": [{"segments": 3}, {"segments": 2}],
        "sensors": {
            "a": {"kind": "accelerometer", "link": 2, "at": "tip", "axes": ["y"]},
            "s": {"kind": "strain_gauge", "link": 1, "position": 0.2, "half_thickness": 0.001},
            "e": {"kind": "encoder", "motor": 2},
        },
    }
    import tomllib

    arm = arm_from_dict(d)
    assert arm_from_dict(tomllib.loads(arm_to_toml(arm))) == arm


def test_a_rod_count_override_keeps_the_instruments():
    arm = arm_from_dict(
        {
            "links": [{"segments": 3}, {"segments": 2}],
            "gravity": [0.0, -9.81],
            "sensors": {"a": {"kind": "accelerometer", "link": 2, "at": "tip"}, "e": {"kind": "encoder", "motor": 1}},
        }
    )
    finer = with_segments(arm, segments=[6])
    assert [link.segments for link in finer.links] == [6, 6]
    assert finer.sensors == arm.sensors and finer.gravity == arm.gravity and finer.payload == arm.payload
    with pytest.raises(ValueError, match=r"sensors\.a\.link"):  # the accelerometer's link is gone
        with_segments(arm, links=1)


@pytest.mark.parametrize(
    "sensor, key",
    [
        ({"kind": "thermometer", "link": 1}, "sensors.x.kind"),
        ({"kind": "encoder", "motor": 1, "link": 1}, "sensors.x.link"),
        ({"kind": "encoder", "motor": 3}, "sensors.x.motor"),
        ({"kind": "encoder", "motor": 1, "counts_per_rev": 0}, "sensors.x.counts_per_rev"),
        ({"kind": "accelerometer", "link": 0, "at": "tip"}, "sensors.x.link"),
        ({"kind": "accelerometer", "link": 1, "position": 1.5}, "sensors.x.position"),
        ({"kind": "accelerometer", "link": 1, "at": "hub"}, "sensors.x.at"),
        ({"kind": "accelerometer", "link": 1, "at": "tip", "axes": ["z"]}, "sensors.x.axes"),
        ({"kind": "strain_gauge", "link": 1, "position": 0.1, "half_thickness": -0.001}, "sensors.x.half_thickness"),
        ({"kind": "strain_gauge", "link": 2, "position": 0.1, "half_thickness": 0.001}, "sensors.x.link"),
        ({"kind": "strain_gauge", "link": 1, "position": -0.1, "half_thickness": 0.001}, "sensors.x.position"),
    ],
)
def test_bad_sensor_is_one_line_naming_the_key(sensor, key):
    links = [{"segments": 3, "length": 0.5}, {"rigid": True, "length": 0.4}]
    with pytest.raises(ValueError, match=key.replace(".", r"\.")) as e:
        arm_from_dict({"links": links, "sensors": {"x": sensor}}, where="arm")
    assert "\n" not in str(e.value)


def test_params_without_sensors_build_the_model_as_before():
    arm = ArmParams(links=(LinkParams(segments=2),), payload=PayloadParams())
    assert ArmModel.from_params(arm).instruments == ()


def test_accelerometer_on_a_prescribed_rigid_rotation_through_a_run():
    """The motor angle prescribed theta(t) (``prescribed.PrescribedMotion``) on a rigid link under
    gravity: the run's readings are the closed form of the kinematic check above, also when the
    signals are added after the run (``simulate(signals=False)``, then ``with_signals``)."""
    from flexarm_pin.simulation.integrate import simulate
    from flexarm_pin.simulation.prescribed import PrescribedMotion

    r, d = 0.31, -0.015
    arm = _arm([{"rigid": True, "length": 0.5}], {"acc": {"kind": "accelerometer", "link": 1, "position": r, "offset": d}})

    def motion(t):
        theta, w, alpha = _rotation(np.asarray(t, dtype=float))
        return np.array([theta]), np.array([w]), np.array([alpha])

    prescribed = PrescribedMotion((0,), motion)
    run = simulate(arm, duration=0.5, output_dt=0.05, prescribed=prescribed)
    later = simulate(arm, duration=0.5, output_dt=0.05, prescribed=prescribed, signals=False)
    assert later.sensors == {}
    later = later.with_signals(arm)
    theta, w, alpha = _rotation(run.t)
    g_x, g_y = -G * np.sin(theta), -G * np.cos(theta)
    expected = np.stack([-r * w**2 - d * alpha - g_x, r * alpha - d * w**2 - g_y], axis=1)
    for result in (run, later):
        np.testing.assert_allclose(result.sensors["acc"], expected, rtol=1e-6, atol=1e-6 * G)


SCENARIO = """[arm]
gravity = [0.0, -9.81]
[[arm.links]]
segments = 4
[arm.sensors.tip_acc]
kind = "accelerometer"
link = 1
at = "tip"
axes = ["y"]
[arm.sensors.gauge]
kind = "strain_gauge"
link = 1
position = POSITION
half_thickness = 0.001
[simulation]
duration = 0.02
output_dt = 0.01
save = "signals"
"""


def test_a_scenario_s_sensors_reach_the_run_file_and_its_csv(tmp_path):
    import subprocess
    import sys

    def flexarm(*args):
        return subprocess.run([sys.executable, "-m", "flexarm_pin.cli", *args], cwd=tmp_path, capture_output=True, text=True)

    (tmp_path / "sc.toml").write_text(SCENARIO.replace("POSITION", "0.1"))
    res = flexarm("simulate", "sc.toml", "-o", "run.npz", "--quiet")
    assert res.returncode == 0, res.stderr
    assert flexarm("export", "run.npz", "-o", "run.csv").returncode == 0
    header = (tmp_path / "run.csv").read_text().splitlines()[0].split(",")
    assert header[-2:] == ["sensor_gauge_m_m", "sensor_tip_acc_y_m_s2"]
    (tmp_path / "bad.toml").write_text(SCENARIO.replace("POSITION", "0.7"))
    res = flexarm("simulate", "bad.toml", "-o", "bad.npz", "--quiet")
    assert res.returncode == 2 and not (tmp_path / "bad.npz").exists()
    assert res.stderr.strip().splitlines()[-1].endswith("arm.sensors.gauge.position must lie on the link, 0 .. 0.5 m, got 0.7")
