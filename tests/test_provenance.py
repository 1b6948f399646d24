"""Provenance: every output records the code, the library versions, the command line, the time
and the resolved integrator settings."""

from __future__ import annotations

import json
from datetime import datetime

import numpy as np
import pinocchio
import scipy

import flexarm_pin
from flexarm_pin.cli import main
from flexarm_pin.core import provenance
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import paper_arm
from flexarm_pin.simulation.integrate import resolved_stepping
from flexarm_pin.simulation.reference import simulate_reference
from flexarm_pin.simulation.results import RunResult
from flexarm_pin.simulation.stepping import DEFAULT_DT, DEFAULT_TOL, Adaptive, Fixed


def test_run_file_records_what_made_it(tmp_path):
    (tmp_path / "sc.toml").write_text("[arm]\n[[arm.links]]\nsegments = 3\n[simulation]\nduration = 0.05\noutput_dt = 0.01\n")
    argv = ["simulate", str(tmp_path / "sc.toml"), "-o", str(tmp_path / "run.npz"), "--quiet"]
    assert main(argv) == 0
    record = RunResult.load(tmp_path / "run.npz").meta["provenance"]
    assert record["versions"]["flexarm_pin"] == flexarm_pin.__version__
    assert record["versions"]["pinocchio"] == pinocchio.__version__
    assert record["versions"]["numpy"] == np.__version__ and record["versions"]["scipy"] == scipy.__version__
    assert record["code_fingerprint"] == provenance.code_fingerprint() and len(record["code_fingerprint"]) == 64
    assert record["command_line"].split() == ["flexarm", *argv]
    created = datetime.fromisoformat(record["created_utc"])
    assert created.utcoffset().total_seconds() == 0
    # one link, damped: the adaptive default is BDF3 at the default tolerance and largest step
    assert record["integrator"] == {
        "method": "imex-bdf3",
        "stepping": "Adaptive",
        "tol": DEFAULT_TOL,
        "max_dt": DEFAULT_DT,
        "order": 3,
    }


def test_resolved_stepping_fills_in_every_default():
    arm = ArmModel.from_params(paper_arm(segments=3))
    assert resolved_stepping(arm, Fixed(2e-3)) == {"method": "imex-bdf2", "stepping": "Fixed", "dt": 2e-3, "order": 2}
    assert resolved_stepping(arm, Adaptive(order=1))["order"] == 1
    assert resolved_stepping(arm)["order"] == 3  # damped springs: BDF3
    undamped = ArmModel.from_params(paper_arm(segments=3, damping=0.0))
    assert resolved_stepping(undamped)["order"] == 2


def test_reference_runs_record_their_tolerances():
    arm = ArmModel.from_params(paper_arm(segments=2))
    run = simulate_reference(arm, duration=0.02, output_dt=0.01, rtol=1e-6, atol=1e-8)
    assert run.meta["provenance"]["integrator"] == {"method": "radau", "rtol": 1e-6, "atol": 1e-8}


def test_markdown_lists_the_record():
    lines = provenance.markdown(provenance.provenance(integrator={"tol": 1e-6}))
    text = "\n".join(lines)
    assert provenance.code_fingerprint() in text and pinocchio.__version__ in text and "tol = 1e-06" in text
    json.dumps(provenance.provenance())  # JSON-ready
