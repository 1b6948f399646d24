"""The validation checks (flexarm_pin.validation), the report (``flexarm validate``) and its
script: energy balance of the paper's linear case, the paper's arm modes, the "13 rods per
wavelength" rule, and smoke runs of the whole report."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flexarm_pin.cli import main
from flexarm_pin.control.trajectories import peisekah
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.model.params import ArmParams
from flexarm_pin.model.torques import Disturbances
from flexarm_pin.simulation.integrate import simulate
from flexarm_pin.simulation.stepping import Fixed
from flexarm_pin.validation import (
    SMOKE_RUN,
    ValidationSettings,
    arm_modes,
    energy_balance,
    energy_study,
    fitted_order,
    local_orders,
    run_validation,
    wavelength_rule,
)

ROOT = Path(__file__).resolve().parents[1]
SMOKE = ["--segments", "4,8", "--reference-segments", "6", "--quiet"]


@pytest.fixture(scope="module")
def paper_arm() -> ArmModel:
    """The paper's 2 x 99 arm (its pin.Data is about 0.5 GB: build it once)."""
    return ArmModel.from_params(ArmParams())


def test_orders_of_exact_power_laws():
    n = np.array([5, 10, 20, 40, 99, 200])
    assert fitted_order(n, -3.0 * n**-2.0) == pytest.approx(2.0, abs=1e-12)
    np.testing.assert_allclose(local_orders(n, 0.7 * n**-1.0), 1.0, atol=1e-12)


# --------------------------------------------------------------------------------------
# Energy balance (below 0.1 % in the paper's linear case)
# --------------------------------------------------------------------------------------


def test_energy_balance_of_the_paper_linear_case(paper_arm):
    study = energy_study(paper_arm, steps=(2e-3, 1e-3))
    assert study.adaptive.relative_residual <= 1e-3, study.adaptive.relative_residual
    residuals = [e.relative_residual for e in study.fixed]
    assert residuals[0] <= 1e-3 and 1.8 <= study.orders[0] <= 2.2, residuals
    # every term is really exercised by this motion
    balance = study.adaptive
    assert balance.exchanged > 10.0  # J
    for term in (balance.motor_work, balance.cogging_work, balance.damping, balance.friction):
        assert np.max(np.abs(term)) > 1e-2  # J


def test_energy_balance_without_dissipation_is_exact_to_the_integrator(three_link_arm):
    """A conservative plant (no dampers, no disturbances): work in = stored energy, at order 2 in dt."""
    links = tuple(replace(link, damping=0.0) for link in three_link_arm.links)
    arm = ArmModel.from_params(replace(three_link_arm, links=links))
    amplitude = np.array([2.0, -1.0, 0.5])  # N m per unit Peisekah acceleration

    def torques(t, q, v):
        return amplitude * peisekah(np.array(t), t_f=0.4, amplitude=1.0)[2] / 10.0

    residuals = []
    for h in (2e-3, 1e-3):
        run = simulate(arm, duration=0.6, controller=torques, output_dt=h, stepping=Fixed(h))
        balance = energy_balance(arm, run, disturbances=Disturbances())
        assert np.all(balance.damping == 0.0) and np.all(balance.friction == 0.0)
        residuals.append(balance.relative_residual)
    assert residuals[1] < 1e-3
    assert 1.8 <= np.log2(residuals[0] / residuals[1]) <= 2.2, residuals


# --------------------------------------------------------------------------------------
# The paper's arm, motors locked and free
# --------------------------------------------------------------------------------------


def test_paper_arm_modes_locked_and_free(paper_arm):
    modes = arm_modes(paper_arm, count=4)
    locked, free = modes.locked.frequencies_hz, modes.free.frequencies_hz
    assert 0.5 < locked[0] < 2.0  # Hz: the hub of link 2 on a 0.5 m strip
    # Rayleigh's theorem of constraint with two motors (the free spectrum also has two rigid modes)
    assert np.all(locked <= free * (1 + 1e-12)) and np.all(free[:-2] <= locked[2:] * (1 + 1e-12))
    assert modes.x.shape == (paper_arm.nv + 1,) and modes.locked_deflections.shape == (paper_arm.nv + 1, 4)


# --------------------------------------------------------------------------------------
# 13 rods per wavelength
# --------------------------------------------------------------------------------------


def test_thirteen_rods_per_wavelength():
    second = wavelength_rule(discretization="second_order")
    paper = wavelength_rule(discretization="paper")
    np.testing.assert_array_equal(second.segments, [4, 10, 17])
    assert np.all(second.actual_rods_per_wavelength >= 13.0)
    assert second.dispersion_error == pytest.approx((np.sin(np.pi / 13) / (np.pi / 13)) ** 2 - 1)
    # second order: a few percent low for every mode, nearing the dispersion estimate (-1.93 %) as k grows
    assert np.all((-0.06 < second.relative_error) & (second.relative_error < second.dispersion_error))
    assert np.all(np.diff(second.relative_error) > 0)
    # paper layout: its O(1/n) boundary error breaks the rule for the low modes
    assert paper.relative_error[0] > 0.2


# --------------------------------------------------------------------------------------
# The report
# --------------------------------------------------------------------------------------


def test_run_validation_and_report(tmp_path):
    from flexarm_pin.report.validation import write_report

    report = run_validation(ValidationSettings(segments=(4, 8), reference_segments=6, energy_steps=(2e-3, 1e-3)))
    assert len(report.frequencies) == 4 and len(report.tip_force) == 6 and len(report.paper_arm) == 2
    assert {c.name.split(":")[0] for c in report.checks} >= {"paper", "second_order"}
    write_report(report, tmp_path / "out")
    text = (tmp_path / "out" / "report.md").read_text()
    names = ("frequency_convergence", "rods_per_wavelength", "elastica_convergence", "elastica_shapes")
    for name in (*names, "energy_balance", "paper_arm_modes"):
        assert f"({name}.png)" in text
        assert (tmp_path / "out" / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "## Checks against their bands" in text and "second_order, tip mass 0.1 kg" in text
    # smaller than the default sizes: every band says so rather than pass or FAIL
    assert all(not c.at_sizes and c.result == SMOKE_RUN for c in report.checks)
    assert "FAIL" not in text and "| 99 rods |" in text and "fitted over 5, 10, 20, 40, 99, 200 rods" in text
    from flexarm_pin.core.provenance import code_fingerprint

    provenance = text.split("## Provenance")[1]  # what made the report, the energy study's stepping resolved
    assert code_fingerprint() in provenance
    assert "integrator: method = imex-bdf3, stepping = Adaptive, tol = 5e-06, max_dt = 0.001, order = 3" in provenance


def test_cli_validate_bad_output_leaves_nothing(tmp_path, capsys):
    target = tmp_path / "file"
    target.write_text("x")
    assert main(["validate", "-o", str(target), *SMOKE]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file"]


def test_cli_validate_bad_segments(capsys, tmp_path):
    assert main(["validate", "-o", str(tmp_path / "r"), "--segments", "4,x"]) == 2
    assert "--segments" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_script_smoke(tmp_path):
    done = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "validate.py"), "-o", str(tmp_path / "s"), *SMOKE],
        check=True,
        capture_output=True,
        text=True,
    )
    assert (tmp_path / "s" / "report.md").exists()
    assert "checks within their bands" in done.stdout


@pytest.mark.slow
def test_full_validation_at_default_sizes():
    """The whole report at its default sizes: every band holds but the orders of the second-order
    layout with the paper's payload (a known defect, docs/model.md)."""
    report = run_validation()
    assert all(c.at_sizes for c in report.checks)
    failed = {c.name for c in report.checks if not c.passed}
    assert failed <= {f"second_order: fitted order of mode {k}, paper payload" for k in (1, 2, 3)}, failed
