"""Instruments on an arm given as URDF: a one-line error naming arm.sensors, exit 2, no run file.

The instruments are mounted on the bodies that the arm's parameters describe (``model.instruments``);
a URDF holds the arm alone, so a scenario whose ``[arm]`` is a URDF cannot carry ``[arm.sensors]``.
The same instruments on the same arm given by its parameters run (``tests/test_instruments.py``).
"""

from __future__ import annotations

import numpy as np

from flexarm_pin.cli import main

SENSORS = '[arm.sensors.enc]\nkind = "encoder"\nmotor = 1\n[simulation]\nduration = 0.01\n'


def test_sensors_on_a_urdf_arm_are_a_one_line_error_and_no_run(tmp_path, capsys):
    (tmp_path / "arm.toml").write_text("[[links]]\nsegments = 3\n")
    assert main(["generate", str(tmp_path / "arm.toml"), "-o", str(tmp_path / "arm.urdf")]) == 0
    (tmp_path / "urdf.toml").write_text('[arm]\nurdf = "arm.urdf"\n' + SENSORS)
    capsys.readouterr()
    assert main(["simulate", str(tmp_path / "urdf.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        "flexarm simulate: error: arm.sensors: instruments need the arm's parameters "
        '([arm] tables or arm = "ARM.toml"), not a URDF'
    )
    assert not (tmp_path / "run.npz").exists()
    # the same arm by its parameters, the same instrument: the run has its column
    (tmp_path / "arm.toml").write_text('[[links]]\nsegments = 3\n[sensors.enc]\nkind = "encoder"\nmotor = 1\n')
    (tmp_path / "params.toml").write_text('arm = "arm.toml"\n[simulation]\nduration = 0.01\n')
    assert main(["simulate", str(tmp_path / "params.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]) == 0
    with np.load(tmp_path / "run.npz") as run:
        assert run["sensor_enc"].shape == run["t"].shape
