"""The modal pre-fit with compliant drives: it scales EI by the link's bending mode, never by a drive's.

A compliant drive adds a mode of its own with the motors held (the link turning against the drive
spring).  Each locked-motor mode's share of strain energy in the drive springs tells the two apart.
Small rig: identify_rigs.rigid_flexible (3 rods) with link 1's drive compliant; the truth is the true
EI (5.0 N m^2) the record was made with, not anything the pre-fit computes.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest
from identify_rigs import STRAIN_FILTER, off, rigid_flexible, write_rig
from rigs.hard_rig_fit import write_config

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.prefit import DRIVE_DOMINATED, drive_energy_share, locked_modes, modal_prefit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.modes import natural_modes

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
PARAMETERS = {"arm.links[2].EI": (0.5, 50.0), "arm.links.damping": (0.01, 1.0), "arm.payload.mass": (0.01, 1.0)}
TRUE_EI = 5.0  # N m^2, link 2 of rigid_flexible


def with_drive(stiffness: float):
    base = rigid_flexible(segments=3)
    return replace(base, links=(replace(base.links[0], drive_stiffness=stiffness, drive_damping=0.1), base.links[1]))


def prefit_of(tmp_path: Path, true, start) -> dict:
    config, _ = write_rig(tmp_path, true, start, sensors=SENSORS, parameters=PARAMETERS)
    return modal_prefit(IdentifyProblem.from_spec(load_identify(config)))


@pytest.mark.parametrize("ei", [2.0, 0.5])
def test_with_a_stiff_drive_the_ei_start_matches_the_models_own_lowest_frequency(tmp_path, ei):
    """Drive 1000 N m/rad: the true arm's lowest locked-motor mode (4.22 Hz) keeps 17 % of its strain energy
    in the drive, its next (10.8 Hz) 81 %: a drive's mode inside the old band (f / 4 to 4 f).  From EI twice
    and half the truth, the EI start lands within 2 % of it (measured 0.5 %); scaled by
    (f_measured / f_model)^2, as if f ~ sqrt(EI), it would land 19 % high from twice the truth."""
    true = with_drive(1000.0)
    start = off(true, ei=ei)
    pre = prefit_of(tmp_path, true, start)
    assert pre["applied"], pre
    arm = ArmModel.from_params(start)
    modes = natural_modes(arm, motors="locked")
    share = drive_energy_share(arm, modes)
    assert pre["f_model_hz"] == pytest.approx(modes.frequencies_hz[0], rel=1e-9)
    assert share[0] < DRIVE_DOMINATED < share[1]
    assert pre["band_hz"][1] < modes.frequencies_hz[1]  # the drive's mode is outside the band searched
    f_true = natural_modes(ArmModel.from_params(true), count=1, motors="locked").frequencies_hz[0]
    assert pre["f_measured_hz"] == pytest.approx(f_true, rel=0.02)
    assert ei * TRUE_EI * pre["ei_factor"] == pytest.approx(TRUE_EI, rel=0.02)
    if ei == 2.0:
        plain = ei * TRUE_EI * (pre["f_measured_hz"] / pre["f_model_hz"]) ** 2
        assert plain > 1.15 * TRUE_EI


def test_a_drives_mode_lowest_skips_the_prefit_with_the_reason(tmp_path):
    """Drive 200 N m/rad, EI four times too high: the start model's lowest locked-motor mode (3.35 Hz) has 94 %
    of its strain energy in the drive spring.  The record's lowest peak (the true arm's 3.01 Hz, 70 % in the
    drive) would scale EI by 0.81 instead of about 0.25: the pre-fit is skipped and says why."""
    true = with_drive(200.0)
    pre = prefit_of(tmp_path, true, off(true, ei=4.0))
    assert not pre["applied"]
    assert pre["drive_energy_share"] > DRIVE_DOMINATED and "drive" in pre["reason"] and "not EI" in pre["reason"]


def test_rigid_drives_keep_the_plain_frequency_scaling(tmp_path):
    """Without a drive spring the frequencies scale with sqrt(EI) exactly: the factor is (f_measured / f_model)^2."""
    true = rigid_flexible(segments=3)
    pre = prefit_of(tmp_path, true, off(true, ei=4.0))
    assert pre["applied"] and pre["drive_energy_share"] == 0.0
    assert pre["ei_factor"] == (pre["f_measured_hz"] / pre["f_model_hz"]) ** 2
    assert pre["band_hz"][1] == 4 * pre["f_model_hz"]


def test_on_the_hard_rig_the_lowest_locked_mode_is_the_links_bending(tmp_path):
    """The hard rig's start arm (tests/rigs/hard_rig_fit.py): its lowest locked-motor mode (1.04 Hz) keeps
    2 % of its strain energy in the drives, and the only drive-dominated mode lies far above the record's
    Nyquist frequency (50 Hz) and the pre-fit's band (up to 4 f).  Its 60 s of motion has no stretch at
    rest: the pre-fit is skipped there, with the reason."""
    data = Path(__file__).parent / "data" / "hard_rig"
    truth = json.loads((data / "truth.json").read_text())
    config = write_config(tmp_path, truth, data / "record.csv")
    problem = IdentifyProblem.from_spec(load_identify(config))
    arm, modes = locked_modes(problem.spec.start)
    share = drive_energy_share(arm, modes)
    assert share[0] < 0.05
    assert all(f > max(50.0, 4 * modes.frequencies_hz[0]) for f in modes.frequencies_hz[share > DRIVE_DOMINATED])
    pre = modal_prefit(problem)
    assert not pre["applied"] and "at rest" in pre["reason"]
