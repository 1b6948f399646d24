"""A synthetic rig for ``flexarm identify``: its record (made by the model) and the datasheet arm to start from.

    python examples/identify/make_records.py [FOLDER]      # writes FOLDER/record.csv and FOLDER/arm.toml
    flexarm identify FOLDER/identify.toml -o out/identify

The true rig: a rigid first link (0.3 m), a flexible second one (4 rods, EI 5 N m^2, damping
0.1 N m s) and a 0.15 kg payload; both motors make a quintic move and rest.  The strain gauges
log the root moment through a 2 Hz second-order low-pass, an accelerometer the tip's y
acceleration; white noise of 1 % of each signal.  The start arm has EI, damping and payload
mass off by +60 %, +100 % and -30 %.
"""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from flexarm_pin.config.files import arm_to_toml
from flexarm_pin.identify.sensor_model import SensorModel
from flexarm_pin.identify.synthetic import rest_to_rest, synthetic_record, write_record
from flexarm_pin.model.params import ArmParams, LinkParams, PayloadParams

TRUE = ArmParams(
    links=(LinkParams(rigid=True, length=0.3, mass=0.3), LinkParams(segments=4, EI=5.0, damping=0.1)),
    payload=PayloadParams(mass=0.15, inertia=0.002),
)


def motion(t):
    a = rest_to_rest(t, t0=0.2, t1=0.8, angle=0.6)
    b = rest_to_rest(t, t0=0.3, t1=0.9, angle=-0.5)
    return np.array([a[0], b[0]]), np.array([a[1], b[1]]), np.array([a[2], b[2]])


def main() -> None:
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent
    sensors = {"root_moment_2": SensorModel(filter_order=2, cutoff_hz=2.0), "tip_acceleration_y": SensorModel()}
    header, rows, levels = synthetic_record(TRUE, motion, duration=3.0, sensors=sensors, noise=0.01, seed=1)
    write_record(folder / "record.csv", header, rows)
    flexible = replace(TRUE.links[1], EI=8.0, damping=0.2)
    start = replace(TRUE, links=(TRUE.links[0], flexible), payload=replace(TRUE.payload, mass=0.105))
    (folder / "arm.toml").write_text(arm_to_toml(start, header="datasheet values: the start of the fit"))
    print(f"wrote {folder / 'record.csv'} (noise levels {levels}) and {folder / 'arm.toml'}")


if __name__ == "__main__":
    main()
