"""This process's arm model and scratch Data for a sweep's points, built once per URDF (model stage).

A study's points mostly share one arm: resolving a point (``points``) and running it
(``worker``) reuse the model of the last URDF seen instead of rebuilding it.
"""

from __future__ import annotations

from typing import Any

from flexarm_pin.core.jsonio import sha256

_MODELS: dict[str, Any] = {}  # this process's ArmModel, by URDF digest (one kept)
_DATA: dict[str, Any] = {}  # and its pin.Data (a 2 x 99 Data is 0.27 GB), built when a point simulates


def arm_model(urdf: str):
    """This worker process's ArmModel for ``urdf``, built once and reused while the arm stays the same."""
    from flexarm_pin.model.arm import ArmModel

    digest = sha256(urdf)
    if digest not in _MODELS:
        _MODELS.clear()
        _DATA.clear()
        _MODELS[digest] = ArmModel.from_urdf(urdf)
    return _MODELS[digest]


def arm_and_data(urdf: str):
    """``arm_model(urdf)`` and this process's one scratch Data for it."""
    arm = arm_model(urdf)
    digest = sha256(urdf)
    if digest not in _DATA:
        _DATA[digest] = arm.create_data()
    return arm, _DATA[digest]
