"""The package fitted to the hard rig (tests/rigs/hard_rig.py, a generator that shares no code with it).

The record: 60 s of closed-loop motion of a 2 x 8-rod arm with a 2 kg body on link 1's end, compliant
drives at both motors and a 0.4 degree tilt; root moments behind a 2 Hz second-order low-pass, AR(1)
noise (phi 0.9).  It is cached in tests/data/hard_rig (the generator takes minutes at its tolerances);
the first test checks that the cache is what the generator makes.  The fit (tests/rigs/hard_rig_fit.py)
takes the first half; benchmarks/identify_hard_rig.py prints every figure of it.  The same record fitted
with the drives taken rigid (the wrong structure, three seeded starts) is set beside it:
``benchmarks/identify_hard_rig.py --structure without-drive-compliance``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from rigs.hard_rig import Rig, generate
from rigs.hard_rig_fit import (
    VALIDATION_WINDOW,
    figures,
    identify_summary,
    report,
    structure_figures,
    structure_report,
    write_config,
)

pytestmark = pytest.mark.slow

DATA = Path(__file__).parent / "data" / "hard_rig"
CHECKED_S = 3.0  # s of the cached record regenerated


@pytest.fixture(scope="module")
def truth():
    return json.loads((DATA / "truth.json").read_text())


@pytest.fixture(scope="module")
def fitted(truth, tmp_path_factory):
    config = write_config(tmp_path_factory.mktemp("hard_rig"), truth, DATA / "record.csv")
    fig = figures(config, truth)
    print(report(fig))
    return fig


def test_the_cached_record_is_the_generators():
    """Motor angles and torques of the first 3 s regenerated (the gauges' noise level depends on the
    whole record's RMS): equal to the integrators' tolerance."""
    cached = np.loadtxt(DATA / "record.csv", delimiter=",", skiprows=1)
    header, rows, truth = generate(Rig(), duration=CHECKED_S, seed=json.loads((DATA / "truth.json").read_text())["seed"])
    assert header == (DATA / "record.csv").read_text().splitlines()[0].split(",")
    k = rows.shape[0]
    assert np.max(np.abs(rows[:, :5] - cached[:k, :5])) < 1e-7
    assert truth["values"] == json.loads((DATA / "truth.json").read_text())["values"]


@pytest.mark.heavy  # the fit takes tens of minutes
def test_the_fit_converges_and_the_validation_half_is_at_the_noise_level(fitted):
    """Measured: the validation half's RMS error 1.078 and 1.026 of the noise level (root moments 1, 2)."""
    assert fitted["status"] == "converged"
    assert fitted["cost"] < fitted["cost_start"]
    for name, ratio in fitted["validation_rms_over_noise"].items():
        assert abs(ratio - 1.0) < 0.2, (name, ratio, VALIDATION_WINDOW)


@pytest.mark.heavy  # the fit takes tens of minutes
def test_the_white_standard_errors_are_too_small_on_coloured_residuals(fitted):
    """The residuals carry the AR(1) noise: lag-1 autocorrelation near 0.9 (measured 0.906, 0.898), where
    the white formula understates the standard errors by about sqrt((1 + phi) / (1 - phi)) = 4.4.  The
    HAC estimate is 3.2 to 4.6 times the white one for every parameter (measured), and the truth lies
    up to 10.2 white standard errors away (arm.links[2].drive_stiffness)."""
    assert all(r > 0.5 for r in fitted["lag1_autocorrelation"])
    assert not fitted["white"]  # the package's verdict, on which flexarm identify prints its warning
    assert all(r["hac_se"] > 2.0 * r["white_se"] for r in fitted["parameters"])
    assert max(abs(r["error_over_white_se"]) for r in fitted["parameters"]) > 3.0


# The drive stiffnesses: the gauges' 2 Hz filter attenuates the drive modes (about 20 Hz) some hundred
# times, and the motor angles are prescribed, so the record barely sees the drives.  Measured: link 1
# 6091 N m/rad (truth 1500, 0.73 HAC standard errors), link 2 178 N m/rad (truth 800, -3.12 HAC standard
# errors: outside three, so not asserted); the package flags both unidentifiable (relative white
# standard errors above 0.25).
DRIVES = ("arm.links[1].drive_stiffness", "arm.links[2].drive_stiffness")


@pytest.mark.heavy  # the fit takes tens of minutes
def test_the_other_parameters_lie_within_three_hac_standard_errors(fitted):
    """EI of both links, the damping, the elbow body's mass and inertia, the tilt and its direction:
    within 3 HAC standard errors (measured: at most 1.86, the elbow body's inertia)."""
    for r in fitted["parameters"]:
        if r["key"] not in DRIVES:
            assert abs(r["error_over_hac_se"]) < 3.0, r


@pytest.mark.heavy  # the fit takes tens of minutes
def test_every_parameter_lies_within_three_of_the_packages_hac_standard_errors(fitted):
    """The package's own HAC standard errors (fit.json's: Andrews' bandwidth, prewhitened), all nine parameters,
    the drive stiffnesses included.  Measured: at most 0.78 (the tilt's direction); link 2's EI, both drive
    stiffnesses and the elbow body's inertia have relative HAC standard errors above 0.25 (unidentifiable)."""
    for r in fitted["parameters"]:
        assert abs(r["error_over_package_hac_se"]) < 3.0, r


@pytest.mark.heavy  # the fit takes tens of minutes
def test_the_drive_stiffnesses_are_reported_unidentifiable(fitted):
    rows = {r["key"]: r for r in fitted["parameters"]}
    for key in DRIVES:
        assert not rows[key]["identifiable"], rows[key]


# --------------------------------------------------------------------------------------
# The same record fitted with the wrong structure: the drives taken rigid
# --------------------------------------------------------------------------------------
WRONG_STARTS = 3  # [fit] starts: the given start and two Latin-hypercube points, seed WRONG_SEED
WRONG_SEED = 1
WRONG_ITERATIONS = 25  # per start (the report says how each stopped)


@pytest.fixture(scope="module")
def without_drives(truth, tmp_path_factory):
    """flexarm identify on the record with no drive_stiffness or drive_damping on either link (seven parameters)."""
    folder = tmp_path_factory.mktemp("hard_rig_without_drive_compliance")
    config = write_config(
        folder / "config", truth, DATA / "record.csv", structure="without-drive-compliance",
        starts=WRONG_STARTS, seed=WRONG_SEED, max_iterations=WRONG_ITERATIONS,
    )  # fmt: skip
    fig = structure_figures(identify_summary(config, folder / "out"))
    print(structure_report("without drive compliance", fig))
    return fig, (folder / "out" / "report.md").read_text()


@pytest.mark.heavy  # three fits of tens of minutes
def test_without_drive_compliance_the_whiteness_warning_fires(without_drives):
    """Measured: lag-1 autocorrelation 0.906 and 0.898, variance 1.047 and 0.940 in noise units: the AR(1)
    noise (phi 0.9) colours the residuals of the right structure alike (0.906, 0.898)."""
    fig, report_md = without_drives
    assert not fig["white"]
    assert all(rho > 0.5 for rho, _ in fig["whiteness"].values())
    assert len(fig["whiteness_warnings"]) == 1 and "the residuals are not white" in report_md


@pytest.mark.heavy  # three fits of tens of minutes
def test_without_drive_compliance_the_multistart_finds_one_minimum_or_says_it_did_not(without_drives):
    """Measured (25 iterations per start): the given start converged (cost 5961 for 6002 residuals); the two
    Latin-hypercube starts, 0.3 and 2.4 times link 1's EI and the tilt's direction turned by up to pi, stopped
    at max_iterations at costs 1.1e7 and 1.2e8: three distinct minima, listed with their costs, and the
    starts that stopped short named."""
    fig, report_md = without_drives
    starts = fig["multistart"]
    assert len(starts["runs"]) == WRONG_STARTS
    if len(starts["minima"]) > 1:
        (warning,) = fig["minima_warnings"]
        assert all(f"{m['cost']:.6g}" in warning and f"{m['cost']:.6g}" in report_md for m in starts["minima"])
        stopped = [r["start"] for r in starts["runs"] if r["status"] != "converged"]
        if stopped:
            assert f"starts {stopped} stopped at max_iterations" in warning
    else:
        assert not fig["minima_warnings"]


@pytest.mark.heavy  # four fits of tens of minutes
def test_this_record_cannot_tell_the_drives_compliance_and_the_reports_say_so(fitted, without_drives):
    """Through 2 Hz gauges with the rotor angles prescribed the record barely sees the drives (with the rotor
    held, the modes that are mostly the drives' lie at 405 and 538 Hz): the rigid-drive fit is as good as the
    right one.  Measured:
    residual variance 0.9944 against 0.9925 in noise units (|r|^2 5961.4 against 5948.1: 13 residual
    variances, above the white chi-square bound of 6 for the two extra parameters but far below it once
    the AR(1) noise's 19-fold loss of independent samples is counted), validation RMS 1.092 and 1.035
    against 1.078 and 1.026 of the noise.  What the reports say instead: the right structure's drive
    stiffnesses are unidentifiable (test_the_drive_stiffnesses_are_reported_unidentifiable)."""
    wrong, _ = without_drives
    assert wrong["status"] == "converged"
    assert fitted["cost"] <= wrong["multistart"]["minima"][0]["cost"]  # the right structure nests the rigid drives
    assert abs(wrong["residual_variance"] - fitted["residual_variance"]) < 0.01
    for name, ratio in wrong["validation_rms_over_noise"].items():
        assert abs(ratio - 1.0) < 0.2, (name, ratio)
        assert abs(ratio - fitted["validation_rms_over_noise"][name]) < 0.05, name
