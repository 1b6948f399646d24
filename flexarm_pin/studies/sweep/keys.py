"""The keys a study's base scenario may give per run kind, shared by the study's checks and the points' resolution."""

from __future__ import annotations

from flexarm_pin.config.files import CONTROL_KEYS as SCENARIO_CONTROL_KEYS

CONTROL_KEYS = {"simulate": set(SCENARIO_CONTROL_KEYS), "paper": {"kp", "kd", "kd_pd"}}  # [control], per run
PAPER_KEYS = {"basis", "degree", "optimizer", "max_evaluations", "max_torque"}  # [paper] of run = "paper"
