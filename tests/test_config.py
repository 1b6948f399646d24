"""Scenario settings: validated on construction, the stepping mapped from TOML in one place."""

from __future__ import annotations

import pytest

from flexarm_pin.config.files import (
    SimulationSettings,
    TrajectorySettings,
    scenario_from_dict,
    stepping_from_options,
    with_segments,
)
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams, paper_arm
from flexarm_pin.model.urdf import UrdfText, arm_to_urdf
from flexarm_pin.simulation.stepping import DEFAULT_DT, DEFAULT_TOL, Adaptive, Fixed


@pytest.mark.parametrize(
    "options, stepping",
    [
        ({}, Adaptive(DEFAULT_TOL, DEFAULT_DT, None)),
        ({"tol": 0}, Fixed(DEFAULT_DT, 2)),
        ({"tol": 0.0, "dt": 1e-4, "order": 3}, Fixed(1e-4, 3)),
        ({"tol": 1e-7}, Adaptive(1e-7, DEFAULT_DT, None)),
        ({"dt": 2e-3, "order": 2}, Adaptive(DEFAULT_TOL, 2e-3, 2)),
    ],
)
def test_toml_stepping_keys_map_onto_one_type(options, stepping):
    assert stepping_from_options(options) == stepping
    assert SimulationSettings(**options).stepping == stepping


@pytest.mark.parametrize(
    "options, message",
    [
        ({"rtol": 1e-3}, "unknown key simulation.rtol"),
        ({"tol": -1.0}, "simulation.tol"),
        ({"dt": 0.0}, "simulation.dt"),
        ({"order": 4}, "simulation.order"),
        ({"order": True}, "simulation.order"),
    ],
)
def test_bad_stepping_keys_are_named(options, message):
    with pytest.raises(ValueError, match=message):
        stepping_from_options(options)


@pytest.mark.parametrize(
    "kw, message",
    [
        ({"kind": "circle"}, "trajectory.kind"),
        ({"kind": "linear", "elbow": 1.7}, "trajectory.elbow"),
        ({"kind": "linear", "elbow": True}, "trajectory.elbow"),
        ({"kind": "linear", "elbow": 0}, "trajectory.elbow"),
        ({"kind": "linear", "t_f": 0.0}, "trajectory.t_f"),
        ({"kind": "linear", "extension": -0.1}, "trajectory.extension"),
        ({"kind": "linear", "t_f": float("nan")}, "trajectory.t_f"),
    ],
)
def test_trajectory_settings_check_their_fields(kw, message):
    with pytest.raises(ValueError, match=message):
        TrajectorySettings(**kw)


def test_trajectory_table_is_checked_not_truncated():
    with pytest.raises(ValueError, match=r"trajectory\.elbow must be 1 or -1, got 1\.7"):
        scenario_from_dict({"trajectory": {"kind": "linear", "elbow": 1.7}}, base=None)
    assert scenario_from_dict({"trajectory": {"kind": "parabolic", "elbow": -1}}, base=None).trajectory.elbow == -1


def test_a_scenario_arm_is_parameters_or_a_urdf(tmp_path):
    params = paper_arm(segments=3)
    (tmp_path / "arm.urdf").write_text(arm_to_urdf(params))
    by_file = scenario_from_dict({"arm": {"urdf": "arm.urdf"}}, tmp_path).arm
    assert isinstance(by_file, UrdfText) and by_file.path == tmp_path / "arm.urdf"
    by_params = scenario_from_dict({"arm": {"links": [{"segments": 3}, {"segments": 3}]}}, tmp_path).arm
    assert isinstance(by_params, ArmParams)
    a, b = ArmModel.from_source(by_file), ArmModel.from_source(by_params)
    assert a.urdf == b.urdf and a.nv == 6
    (tmp_path / "empty.urdf").write_text(" ")
    with pytest.raises(ValueError, match=r"arm\.urdf"):
        scenario_from_dict({"arm": {"urdf": "empty.urdf"}}, tmp_path)


def test_segment_overrides_name_parameters_not_flags():
    for kw, message in (
        ({"links": 0}, "links must be an integer of at least 1"),
        ({"segments": [3, 4, 5]}, "segments gives 3 values for 2 links"),
        ({"segments": [0]}, "link.segments must be at least 1"),
    ):
        with pytest.raises(ValueError, match=message) as info:
            with_segments(ArmParams(), **kw)
        assert "--" not in str(info.value)
    assert [link.segments for link in with_segments(ArmParams(), links=3, segments=[2]).links] == [2, 2, 2]


@pytest.mark.parametrize(
    "options, message",
    [
        ({"dt": 1e300}, r"^simulation\.dt = 1e\+300 s exceeds simulation\.duration = 1\.5 s$"),
        ({"duration": 0.5, "output_dt": 0.6}, r"^simulation\.output_dt = 0\.6 s exceeds simulation\.duration = 0\.5 s"),
        (
            {"tol": 0, "dt": 1e-3, "output_dt": 5e-4},
            r"^simulation\.output_dt = 0\.0005 s is below simulation\.dt = 0\.001 s: fixed steps \(simulation\.tol = 0\)",
        ),
        ({"duration": 1e5}, r"^simulation\.duration = 100000 s at simulation\.output_dt = 0\.001 s gives 1e\+08 samples"),
        ({"dt": 1e-12}, r"^simulation\.dt = 1e-12 s is below the smallest step the integrator takes, 1e-10 s$"),
        ({"duration": float("inf")}, r"^simulation\.duration must be finite"),
        ({"tol": float("nan")}, r"^simulation\.tol must be finite"),
        ({"order": 2.0}, r"^simulation\.order must be 1, 2 or 3"),
        ({"save": "joints"}, r"^simulation\.save must be one of 'all', 'ends', 'signals'"),
    ],
)
def test_settings_that_do_not_fit_together_name_both_keys(options, message):
    with pytest.raises(ValueError, match=message):
        SimulationSettings(**options)


@pytest.mark.parametrize(
    "options",
    [
        {"duration": 5e-4, "output_dt": 1e-4},  # shorter than the default largest step: that step just shrinks
        {"dt": 5e-3, "output_dt": 1e-3},  # adaptive steps may be longer than the sampling
        {"tol": 0, "dt": 1e-3, "output_dt": 1e-3},
        {"duration": 9e3},  # 9e6 samples, below the 1e7 a run holds at most
    ],
)
def test_settings_at_their_limits_are_accepted(options):
    SimulationSettings(**options)
