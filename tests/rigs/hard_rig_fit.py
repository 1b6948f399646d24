"""Fitting the hard rig (``hard_rig``) with the package: the start arm, the config, the fit and its figures.

Shared by tests/test_identify_hard_rig.py and benchmarks/identify_hard_rig.py.  The generator itself
stays free of the package; this module is the package's side.

The fit: the record's first half (0-30 s of 60 s), its motor angles prescribed, both root moments
through the 2 Hz second-order filter the rig's gauges have (the sensor model's ``filter_order = 2``),
the noise level given (the rig's AR(1) standard deviation: the fourth-difference estimate means nothing
behind a low-pass), nine parameters from a start away from the truth.  Figures: every parameter's
error in its white standard errors and in HAC (Newey-West) standard errors computed here from the
fit's Jacobian and residuals, the residuals' lag-1 autocorrelation, and the validation half's RMS
error over the noise level.  ``structure = "without-drive-compliance"`` fits the same record with the drives
taken rigid; ``identify_summary`` and ``structure_figures`` run it through ``flexarm identify``'s library
call and read what its fit.json says.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from flexarm_pin.config.arm_file import arm_from_dict, arm_to_toml
from flexarm_pin.identify.config import load_identify
from flexarm_pin.identify.fitting import fit
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.statistics import rms_by_signal, statistics

FIT_WINDOW = (0.0, 30.0)
VALIDATION_WINDOW = (30.0, 60.0)
SIGNALS = ("root_moment_1", "root_moment_2")
# key -> (start factor on the truth, or the start itself for the angle; bounds as factors, or absolute for the angle)
PARAMETERS = {
    "arm.links[1].EI": (1.3, (0.2, 5.0)),
    "arm.links[2].EI": (0.8, (0.2, 5.0)),
    "arm.links.damping": (2.0, (0.1, 10.0)),
    "arm.links[1].drive_stiffness": (1.5, (0.1, 10.0)),
    "arm.links[2].drive_stiffness": (0.7, (0.1, 10.0)),
    "arm.links[1].end_body.mass": (0.7, (0.2, 5.0)),
    "arm.links[1].end_body.inertia": (1.5, (0.1, 10.0)),
    "arm.gravity.tilt": (0.5, (0.1, 10.0)),
    "arm.gravity.angle": (None, (-math.pi, math.pi)),
}
START_ANGLE = -0.5  # rad, the start's direction of the in-plane gravity (the truth's: -1.2)
DRIVE_KEYS = ("arm.links[1].drive_stiffness", "arm.links[2].drive_stiffness")
# the fitted model's structure: the rig's ("right"), or with the drives taken rigid ("without-drive-compliance": no
# drive_stiffness or drive_damping on either link, the drive stiffnesses not fitted, everything else as "right")
STRUCTURES = ("right", "without-drive-compliance")
HAC_LAGS = 100  # samples (1 s at 100 Hz): the residuals' correlation (the AR(1) noise, 0.9^100 ~ 3e-5, and the model error)


def fitted_parameters(structure: str) -> dict:
    """PARAMETERS of the structure: without drive compliance, no drive stiffness."""
    if structure not in STRUCTURES:
        raise ValueError(f"structure must be one of {', '.join(STRUCTURES)}, not {structure!r}")
    return {k: v for k, v in PARAMETERS.items() if structure == "right" or k not in DRIVE_KEYS}


def start_arm(truth: dict, structure: str = "right") -> dict:
    """The truth's arm-file dict with the fitted values moved to their starts (the drives rigid without drive compliance)."""
    d = json.loads(json.dumps(truth["arm"]))
    values = truth["values"]
    fitted_parameters(structure)  # the structure checked
    for i in (1, 2):
        link = d["links"][i - 1]
        link["EI"] = values[f"arm.links[{i}].EI"] * PARAMETERS[f"arm.links[{i}].EI"][0]
        link["damping"] = values[f"arm.links[{i}].damping"] * PARAMETERS["arm.links.damping"][0]
        if structure == "right":
            link["drive_stiffness"] = values[f"arm.links[{i}].drive_stiffness"] * PARAMETERS[f"arm.links[{i}].drive_stiffness"][0]
        else:
            del link["drive_stiffness"], link["drive_damping"]
    body = d["links"][0]["end_body"]
    body["mass"] *= PARAMETERS["arm.links[1].end_body.mass"][0]
    body["inertia"] *= PARAMETERS["arm.links[1].end_body.inertia"][0]
    tilt = values["arm.gravity.tilt"] * PARAMETERS["arm.gravity.tilt"][0]
    g = 9.80665 * math.sin(tilt)
    d["gravity"] = [g * math.cos(START_ANGLE), g * math.sin(START_ANGLE)]
    return d


def truth_of(key: str, truth: dict) -> float:
    values = truth["values"]
    if key == "arm.links.damping":
        assert values["arm.links[1].damping"] == values["arm.links[2].damping"]
        return values["arm.links[1].damping"]
    return values[key]


def write_config(
    folder: Path,
    truth: dict,
    record: Path,
    *,
    max_iterations: int = 40,
    workers: int = 2,
    structure: str = "right",
    starts: int = 1,
    seed: int = 0,
) -> Path:
    """arm.toml (the start) and identify.toml in ``folder`` for the record ``record``; the config's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "arm.toml").write_text(arm_to_toml(arm_from_dict(start_arm(truth, structure))))
    f = truth["filter"]
    lines = [
        'arm = "arm.toml"',
        f"fit_window = [{FIT_WINDOW[0]}, {FIT_WINDOW[1]}]",
        f"validation_window = [{VALIDATION_WINDOW[0]}, {VALIDATION_WINDOW[1]}]",
        f'[fit]\nprefit = "none"\nmax_iterations = {max_iterations}\nworkers = {workers}\nstarts = {starts}\nseed = {seed}',
        f'[[record]]\nfile = "{record.resolve()}"\ninputs = "motor_angles"',
    ]
    for name in SIGNALS:
        lines += [
            f"[sensors.{name}]",
            f"filter_order = {f['order']}\ncutoff_hz = {f['cutoff_hz']}\ndamping_ratio = {f['damping_ratio']}",
            f"noise = {truth['noise'][name]}",
        ]
    for key, (factor, bounds) in fitted_parameters(structure).items():
        value = truth_of(key, truth)
        if factor is None:
            lines += ["[[parameter]]", f'key = "{key}"', f"start = {START_ANGLE}", f"bounds = [{bounds[0]}, {bounds[1]}]"]
        else:
            lines += ["[[parameter]]", f'key = "{key}"', f"bounds = [{value * bounds[0]}, {value * bounds[1]}]"]
    config = folder / "identify.toml"
    config.write_text("\n".join(lines) + "\n")
    return config


def hac_standard_errors(jacobian: np.ndarray, residual_blocks: list[np.ndarray]) -> np.ndarray:
    """Newey-West standard errors of the coordinates z, (p,): (J^T J)^-1 S (J^T J)^-1 with S the Bartlett-weighted
    sum of the score's autocovariances up to HAC_LAGS, within each signal's block of samples."""
    A_inv = np.linalg.inv(jacobian.T @ jacobian)
    S = np.zeros_like(A_inv)
    start = 0
    for r in residual_blocks:
        g = jacobian[start : start + r.size] * r[:, None]
        start += r.size
        S += g.T @ g
        for lag in range(1, HAC_LAGS + 1):
            gamma = g[lag:].T @ g[:-lag]
            S += (1 - lag / (HAC_LAGS + 1)) * (gamma + gamma.T)
    return np.sqrt(np.diag(A_inv @ S @ A_inv))


def figures(config: Path, truth: dict) -> dict:
    """Fit the config and measure it against the truth (module docstring)."""
    problem = IdentifyProblem.from_spec(load_identify(config))
    result = fit(problem)
    stats = statistics(problem, result)
    runs = problem.runs(result.values, through="end")  # the fit window and the validation half
    predicted = problem.predicted(result.values, runs)
    blocks = [r for rec in problem.residual_parts(predicted) for r in rec.values()]
    se_z_hac = hac_standard_errors(result.jacobian, blocks)
    rows = []
    for i, (p, par) in enumerate(zip(stats["parameters"], problem.spec.parameters, strict=True)):
        true = truth_of(p["key"], truth)
        se_hac = p["value"] * se_z_hac[i] if par.log else (par.upper - par.lower) * se_z_hac[i]
        error = p["value"] - true
        rows.append({
            "key": p["key"], "true": true, "value": p["value"], "error": error,
            "white_se": p["standard_error"], "hac_se": float(se_hac),
            "error_over_white_se": error / p["standard_error"], "error_over_hac_se": error / se_hac,
            "package_hac_se": p["standard_error_hac"], "error_over_package_hac_se": error / p["standard_error_hac"],
            "identifiable": p["identifiable"], "relative_white_se": p["relative_standard_error"],
        })  # fmt: skip
    lag1 = [float(np.corrcoef(r[1:], r[:-1])[0, 1]) for r in blocks]
    validation = rms_by_signal(problem, predicted, window="validation")
    fit_rms = rms_by_signal(problem, predicted, window="fit")
    return {
        "status": result.status,
        "iterations": result.n_iterations,
        "simulations": result.nfev,
        "wall_time_s": result.wall_time_s,
        "cost_start": result.cost_start,
        "cost": result.cost,
        "residual_variance": stats["residual_variance"],
        "white": stats["white"],  # False: flexarm identify prints its warning that the residuals are not white
        "lag1_autocorrelation": lag1,
        "parameters": rows,
        "fit_rms_over_noise": {d["signal"]: d["rms_over_noise"] for d in fit_rms},
        "validation_rms_over_noise": {d["signal"]: d["rms_over_noise"] for d in validation},
    }


def report(fig: dict) -> str:
    lines = [
        f"fit: {fig['status']}, {fig['iterations']} iterations, {fig['simulations']} simulations, "
        f"{fig['wall_time_s']:.0f} s; cost {fig['cost_start']:.4g} -> {fig['cost']:.4g}; "
        f"residual variance {fig['residual_variance']:.3g} (1: white residuals at the noise level)",
        "residuals' lag-1 autocorrelation: " + ", ".join(f"{x:.3f}" for x in fig["lag1_autocorrelation"]),
        f"{'parameter':32s} {'true':>10s} {'fitted':>11s} {'err/white SE':>13s} {'err/HAC SE':>11s} {'HAC/white':>10s}",
    ]
    for r in fig["parameters"]:
        lines.append(
            f"{r['key']:32s} {r['true']:10.5g} {r['value']:11.6g} {r['error_over_white_se']:13.2f} "
            f"{r['error_over_hac_se']:11.2f} {r['hac_se'] / r['white_se']:10.2f}"
        )
    for window in ("fit", "validation"):
        rms = fig[f"{window}_rms_over_noise"]
        lines.append(f"{window} RMS error / noise level: " + ", ".join(f"{k} {v:.3f}" for k, v in rms.items()))
    return "\n".join(lines)


def identify_summary(config: Path, out_dir: Path, *, progress=None) -> dict:
    """``flexarm identify`` on the config as a library call: out_dir's fit.json, report.md and figures; fit.json's contents."""
    from flexarm_pin.identify.outputs import identify_to_dir

    return identify_to_dir(load_identify(config), out_dir, progress=progress)


def structure_figures(summary: dict, truth: dict | None = None) -> dict:
    """What a lab reads off fit.json to judge the fitted structure: how the fit stopped, the residual variance
    and each signal's lag-1 autocorrelation and variance in noise units, the whiteness warning, the
    validation RMS error over the noise level, and the multi-start's distinct minima.  With ``truth``:
    each parameter's error over its white and its HAC standard error (the package's)."""
    stats = summary["statistics"]
    errors = {}
    for p in summary["parameters"] if truth else ():
        error = p["value"] - truth_of(p["key"], truth)
        errors[p["key"]] = (error / p["standard_error"], error / p["standard_error_hac"])
    starts = summary["multistart"]
    return {
        "status": summary["fit"]["status"],
        "message": summary["fit"]["message"],
        "iterations": summary["fit"]["iterations"],
        "simulations": starts["simulations"] if starts else summary["fit"]["simulations"],
        "wall_time_s": summary["fit"]["wall_time_s"],
        "residual_variance": stats["residual_variance"],
        "white": stats["white"],
        "whiteness": {w["signal"]: (w["lag1_autocorrelation"], w["variance_over_noise"]) for w in stats["whiteness"]},
        "whiteness_warnings": [w for w in summary["warnings"] if w.startswith("the residuals are not white")],
        "minima_warnings": [w for w in summary["warnings"] if "distinct minima" in w],
        "fit_rms_over_noise": {d["signal"]: d["rms_over_noise"] for d in summary["residual_rms"]["fit"]},
        "validation_rms_over_noise": {d["signal"]: d["rms_over_noise"] for d in summary["residual_rms"]["validation"]},
        "parameters": {p["key"]: (p["value"], p["standard_error"], p["standard_error_hac"]) for p in summary["parameters"]},
        "multistart": starts,
        "errors_over_se": errors,
    }


def structure_report(name: str, fig: dict) -> str:
    lines = [
        f"{name}: {fig['status']} ({fig['message']}), {fig['iterations']} iterations of the best start, "
        f"{fig['simulations']} simulations in all; residual variance {fig['residual_variance']:.4g} in noise units"
    ]
    for signal, (rho, var) in fig["whiteness"].items():
        lines.append(f"  {signal}: lag-1 autocorrelation {rho:.3f}, variance {var:.4g} in noise units")
    lines.append(
        "  RMS error / noise: fit " + ", ".join(f"{v:.3f}" for v in fig["fit_rms_over_noise"].values())
        + "; validation " + ", ".join(f"{v:.3f}" for v in fig["validation_rms_over_noise"].values())
    )  # fmt: skip
    for key, (value, se, se_hac) in fig["parameters"].items():
        line = f"  {key:32s} {value:11.6g} +- {se:.3g} (white), {se_hac:.3g} (HAC)"
        if key in fig["errors_over_se"]:
            white, hac = fig["errors_over_se"][key]
            line += f"; error {white:+.2f} white SE, {hac:+.2f} HAC SE"
        lines.append(line)
    starts = fig["multistart"]
    if starts:
        for run in starts["runs"]:
            lines.append(f"  start {run['start']}: {run['status']}, cost {run['cost']:.6g}, {run['simulations']} simulations")
        lines.append(
            f"  {len(starts['minima'])} distinct minima, costs "
            + ", ".join(f"{m['cost']:.6g} (starts {m['starts']})" for m in starts["minima"])
            + f"; best two indistinguishable: {starts['best_two_indistinguishable']}"
        )
    lines += [f"  warning: {w}" for w in fig["whiteness_warnings"] + fig["minima_warnings"]]
    return "\n".join(lines)
