"""A wrong structure told from the right one by the report, on a record that sees the drive.

The small rig of tests/test_drive_compliance.py: a rigid link 1 behind a compliant drive (200 N m/rad,
0.1 N m s/rad: a 5 Hz mode against the prescribed rotor), a flexible link 2, a root moment behind a
2 Hz filter and an unfiltered tip accelerometer, white noise of 1 % (the model's own record, seeded).
Fitted twice from the same EI start: with the drive's stiffness and damping (the right structure) and
with the drive taken rigid (the wrong one).  Against the hard rig (tests/test_identify_hard_rig.py),
whose 2 Hz gauges barely see its drives, this record's accelerometer sees the drive's mode.
"""

from __future__ import annotations

from dataclasses import replace

import pytest
from identify_rigs import STRAIN_FILTER, rigid_flexible, write_rig

from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.outputs import identify_to_dir
from flexarm_pin.identify.sensor_model import SensorModel

SENSORS = {"root_moment_2": STRAIN_FILTER, "tip_acceleration_y": SensorModel()}
COMMON = {"arm.links[2].EI": (0.5, 50.0), "arm.links.damping": (0.01, 1.0)}
DRIVE = {"arm.links[1].drive_stiffness": (20.0, 2000.0), "arm.links[1].drive_damping": (0.01, 1.0)}


def fitted(folder, *, drive: bool) -> dict:
    base = rigid_flexible(segments=3)
    true = replace(base, links=(replace(base.links[0], drive_stiffness=200.0, drive_damping=0.1), base.links[1]))
    if drive:
        start = replace(
            true, links=(replace(true.links[0], drive_stiffness=300.0, drive_damping=0.3), replace(true.links[1], EI=6.0))
        )
    else:
        start = replace(base, links=(base.links[0], replace(base.links[1], EI=6.0)))
    parameters = {**COMMON, **DRIVE} if drive else COMMON
    config, _ = write_rig(folder, true, start, sensors=SENSORS, parameters=parameters, extra='[fit]\nprefit = "none"')
    return identify_to_dir(load_identify(config), folder / "out")


@pytest.mark.slow  # two fits, about 40 s
def test_the_report_tells_a_rigid_drive_from_a_compliant_one(tmp_path):
    """Measured: the right structure's residual variance 0.974 in noise units, lag-1 autocorrelation 0.01 and
    -0.01, validation RMS 0.98 and 0.94 of the noise, no whiteness warning (EI 5.007 for 5.0, the drive
    199.95 N m/rad); the rigid drive's 176, lag-1 0.994 and 0.995, validation 4.9 and 8.9 of the noise, and
    the warning (EI 2.17, the damping at its lower bound)."""
    right = fitted(tmp_path / "right", drive=True)
    wrong = fitted(tmp_path / "wrong", drive=False)
    assert right["fit"]["status"] == "converged" and wrong["fit"]["status"] == "converged"
    assert right["statistics"]["white"] and not any("not white" in w for w in right["warnings"])
    assert right["statistics"]["residual_variance"] == pytest.approx(1.0, abs=0.15)
    assert all(abs(d["rms_over_noise"] - 1) < 0.15 for d in right["residual_rms"]["validation"])
    assert not wrong["statistics"]["white"] and any("the residuals are not white" in w for w in wrong["warnings"])
    assert all(w["lag1_autocorrelation"] > 0.5 for w in wrong["statistics"]["whiteness"])
    assert wrong["statistics"]["residual_variance"] > 20 * right["statistics"]["residual_variance"]
    assert all(d["rms_over_noise"] > 3 for d in wrong["residual_rms"]["validation"])
