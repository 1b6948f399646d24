"""A link's damping given as the damping ratio of its first clamped-free mode (``damping_ratio``)."""

from __future__ import annotations

import json
import re
import tomllib

import numpy as np
import pinocchio as pin
import pytest
from scipy.integrate import solve_ivp
from scipy.signal import find_peaks

from flexarm_pin.cli import main
from flexarm_pin.config.files import arm_from_dict, arm_to_toml, defaulted_keys, load_arm
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import damping_ratios, natural_modes
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams
from flexarm_pin.model.urdf import arm_to_urdf

ZETA = 0.01


def one_link_toml(segments: int, *, discretization: str = "paper", damping_key: str = f"damping_ratio = {ZETA}") -> str:
    """A single link, no payload: the arm's clamped (motors locked) modes are the link's own."""
    return (
        f'[[links]]\nsegments = {segments}\ndiscretization = "{discretization}"\n{damping_key}\n'
        "[payload]\nmass = 0.0\ninertia = 0.0\n"
    )


@pytest.mark.parametrize("discretization", ["paper", "second_order"])
@pytest.mark.parametrize("segments", [10, 20, 40, 99])
def test_flexarm_modes_reports_the_ratio_at_every_rod_count(tmp_path, capsys, segments, discretization):
    arm_toml = tmp_path / "arm.toml"
    arm_toml.write_text(one_link_toml(segments, discretization=discretization))
    assert main(["modes", str(arm_toml), "--count", "1", "--motors", "locked"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["damping_ratios"][0] == pytest.approx(ZETA, rel=0.01)


def test_the_coefficient_differs_between_rod_counts_and_the_ratio_does_not(tmp_path, capsys):
    """The same per-joint ``damping`` halves the ratio when the rods double; the ratio form keeps it."""
    ratios = {}
    for key in ("damping = 0.05", f"damping_ratio = {ZETA}"):
        for segments in (20, 40):
            arm_toml = tmp_path / "arm.toml"
            arm_toml.write_text(one_link_toml(segments, damping_key=key))
            assert main(["modes", str(arm_toml), "--count", "1"]) == 0
            ratios[key, segments] = json.loads(capsys.readouterr().out)["damping_ratios"][0]
    assert ratios["damping = 0.05", 40] == pytest.approx(ratios["damping = 0.05", 20] / 2, rel=0.05)
    assert ratios[f"damping_ratio = {ZETA}", 40] == pytest.approx(ratios[f"damping_ratio = {ZETA}", 20], rel=0.01)


def test_clamped_free_omega_is_pinocchios_locked_motor_frequency():
    for discretization in ("paper", "second_order"):
        link = LinkParams(segments=15, discretization=discretization)
        arm = ArmModel.from_params(ArmParams(links=(link,), payload=PayloadParams(mass=0.0, inertia=0.0)))
        omega = natural_modes(arm, count=1, motors="locked").omega[0]
        assert link.clamped_free_omega == pytest.approx(omega, rel=1e-10)


def clamped_free_decay(arm: ArmModel, q0: np.ndarray, *, duration: float) -> tuple[np.ndarray, np.ndarray]:
    """Nonlinear motion with the motor held (its acceleration zero), springs and dampers read from the URDF:
    M_rr a_r = -(kappa q + c v + nle)_r on the other joints, scipy's DOP853.  Returns t and the end's y."""
    model, data = arm.model, arm.create_data()
    free = np.setdiff1d(np.arange(arm.nv), arm.motor_v)
    end = arm.end_frames[-1]

    def rhs(_t, y):
        q, v = y[: arm.nv], y[arm.nv :]
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        tau = -arm.stiffness * q - arm.damping * v - pin.nonLinearEffects(model, data, q, v)
        a = np.zeros(arm.nv)
        a[free] = np.linalg.solve(M[np.ix_(free, free)], tau[free])
        return np.concatenate([v, a])

    t = np.linspace(0.0, duration, 20001)
    sol = solve_ivp(
        rhs, (0.0, duration), np.concatenate([q0, np.zeros(arm.nv)]), method="DOP853", t_eval=t, rtol=1e-10, atol=1e-13
    )
    assert sol.success
    y = np.empty(len(t))
    for j, q in enumerate(sol.y[: arm.nv].T):
        pin.framesForwardKinematics(model, data, q)
        y[j] = data.oMf[end].translation[1]
    return t, y


def test_free_decay_of_the_clamped_link_has_the_ratio():
    """Independent of the eigen-analysis: the log decrement of a small first-mode decay, delta = 2 pi zeta / sqrt(1 - zeta^2)."""
    arm = ArmModel.from_params(arm_from_dict(tomllib.loads(one_link_toml(10))))
    shape = natural_modes(arm, count=1).shapes[:, 0]
    q0 = 1e-3 * shape / np.abs(shape).max()
    _, y = clamped_free_decay(arm, q0, duration=3.0)
    peaks, _ = find_peaks(y)
    assert len(peaks) >= 15
    cycles = len(peaks) - 1
    delta = np.log(y[peaks[0]] / y[peaks[-1]]) / cycles
    zeta = delta / np.sqrt(4 * np.pi**2 + delta**2)
    assert zeta == pytest.approx(ZETA, rel=0.03)


def test_the_damping_key_gives_the_same_urdf_as_before():
    """Without damping_ratio the pseudo-joint damping is the damping given, bit for bit."""
    d = {"links": [{"segments": 12, "damping": 0.07}, {"segments": 9, "damping": 0.2, "discretization": "second_order"}]}
    arm = arm_from_dict(d)
    expected = ArmParams(
        links=(LinkParams(segments=12, damping=0.07), LinkParams(segments=9, damping=0.2, discretization="second_order"))
    )
    assert arm_to_urdf(arm) == arm_to_urdf(expected)
    assert all(link.damping_ratio is None for link in arm.links)
    dampers = re.findall(r'<joint name="link(\d)_(joint\d+|clamp)".*?<dynamics damping="([^"]+)"', arm_to_urdf(arm), re.S)
    assert {(i, kind == "clamp", float(c)) for i, kind, c in dampers} == {("1", False, 0.07), ("2", False, 0.2), ("2", True, 0.4)}


def test_the_ratio_is_kept_when_the_rods_change_and_written_back(tmp_path):
    from flexarm_pin.config.files import with_segments

    arm = arm_from_dict({"links": [{"segments": 20, "damping_ratio": ZETA}]})
    finer = with_segments(arm, segments=[80])
    assert finer.links[0].damping_ratio == ZETA
    assert finer.links[0].damping == pytest.approx(
        2 * ZETA * finer.links[0].spring_stiffness / finer.links[0].clamped_free_omega, rel=1e-12
    )
    path = tmp_path / "arm.toml"
    path.write_text(arm_to_toml(finer))
    assert "damping =" not in path.read_text()
    assert load_arm(path) == finer


def test_damping_ratio_counts_as_giving_the_damping():
    assert "links[1].damping" not in defaulted_keys({"links": [{"damping_ratio": ZETA}]})
    assert "links[1].damping" in defaulted_keys({"links": [{"EI": 1.0}]})


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"damping": 0.1, "damping_ratio": ZETA}, "arm.links[1]: give damping or damping_ratio, not both"),
        (
            {"viscous_modulus": 1e8, "youngs_modulus": 2e11, "second_moment": 3e-11, "damping_ratio": ZETA},
            "give viscous_modulus or damping_ratio, not both",
        ),
        ({"damping_ratio": -0.01}, "arm.links[1].damping_ratio must be non-negative"),
        ({"damping_ratio": float("nan")}, "arm.links[1].damping_ratio must be finite"),
        ({"damping_ratio": "0.01"}, "arm.links[1].damping_ratio must be a number"),
        ({"damping_ratio": ZETA, "rigid": True}, "arm.links[1].damping_ratio does not apply to a rigid link"),
        ({"damping_ratio": ZETA, "segments": 1}, "arm.links[1].damping_ratio needs a flexible mode"),
    ],
)
def test_bad_damping_ratio_is_one_line_naming_the_key(table, message):
    with pytest.raises(ValueError) as e:
        arm_from_dict({"links": [table]})
    assert message in str(e.value)
    assert "\n" not in str(e.value)


def test_python_api_refuses_a_bad_ratio():
    with pytest.raises(ValueError, match=r"link\.damping_ratio must be non-negative"):
        LinkParams(damping_ratio=-1.0)


def test_identify_fits_the_damping_ratio_and_it_holds_at_another_rod_count(tmp_path):
    """A rigid-flexible rig whose flexible link has damping_ratio 0.02, the fit started from a damping
    coefficient twice too high: the fitted ratio within 10 %, and the identified arm refined to 40 rods
    keeps it on the link's first clamped-free mode."""
    from dataclasses import replace

    from identify_rigs import rigid_flexible, write_rig

    from flexarm_pin.config.files import with_segments
    from flexarm_pin.identify.config import load_identify
    from flexarm_pin.identify.fitting import fit
    from flexarm_pin.identify.parameters import arm_with
    from flexarm_pin.identify.problem import IdentifyProblem
    from flexarm_pin.identify.sensor_model import SensorModel

    rig = rigid_flexible()
    true = replace(rig, links=(rig.links[0], replace(rig.links[1], damping_ratio=0.02)))
    start = replace(rig, links=(rig.links[0], replace(rig.links[1], damping=2 * true.links[1].damping)))
    assert start.links[1].damping_ratio is None
    sensors = {"tip_acceleration_y": SensorModel()}
    config, _ = write_rig(tmp_path, true, start, sensors=sensors, parameters={"arm.links[2].damping_ratio": (1e-3, 0.5)})
    problem = IdentifyProblem.from_spec(load_identify(config))
    assert problem.spec.parameters[0].start == pytest.approx(start.links[1].clamped_free_damping_ratio, rel=1e-12)
    result = fit(problem)
    assert result.status == "converged"
    (zeta,) = result.values
    assert zeta == pytest.approx(0.02, rel=0.1)
    identified = arm_with(start, {"arm.links[2].damping_ratio": zeta})
    assert identified.links[1].damping_ratio == zeta
    finer = with_segments(identified, segments=[1, 40]).links[1]
    alone = ArmModel.from_params(ArmParams(links=(finer,), payload=PayloadParams(mass=0.0, inertia=0.0)))
    assert damping_ratios(alone, natural_modes(alone, count=1))[0] == pytest.approx(zeta, rel=0.01)


def test_flexarm_show_gives_the_ratio_and_the_damping_it_gives(tmp_path, capsys):
    arm_toml = tmp_path / "arm.toml"
    arm_toml.write_text(one_link_toml(20))
    assert main(["show", str(arm_toml), "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert "links[1].damping" not in shown["defaulted"]
    link = shown["links"][0]
    expected = LinkParams(segments=20, damping_ratio=ZETA)
    assert link["damping_ratio"] == ZETA and link["damping"] == expected.damping
    assert main(["show", str(arm_toml)]) == 0
    assert "damping ratio:  0.01 (first clamped-free mode" in capsys.readouterr().out
