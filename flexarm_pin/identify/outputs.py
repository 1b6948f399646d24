"""``flexarm identify`` as a library call: config -> fit -> DIR/identified.toml, fit.json, report.md and figures.

IdentifySpec -> identify.fit_starts (checkpoint in DIR; the fit's runs to each fit window's end) -> the runs
through the validation windows and the held-out records (once) -> statistics, residual RMS, discretization check
-> report.identify (figures, markdown) -> files, written atomically once the fit has finished
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from flexarm_pin.config.arm_file import arm_to_toml
from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.jsonio import json_default
from flexarm_pin.core.provenance import provenance
from flexarm_pin.identify.config import IdentifySpec
from flexarm_pin.identify.fitting import SHIFT_LIMIT, discretization_check, fit_starts
from flexarm_pin.identify.prefit import spectrum
from flexarm_pin.identify.problem import IdentifyProblem
from flexarm_pin.identify.records import signal_unit, window_slice
from flexarm_pin.identify.sensor_model import sensor_models_toml
from flexarm_pin.identify.statistics import rms_by_signal, statistics
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.preshape.optimize import IterationLog
from flexarm_pin.report.identify import plot_overlays, plot_spectra, report_markdown, write_figures
from flexarm_pin.simulation.integrate import resolved_stepping

CHECKPOINT = "identify_checkpoint.json"
_SPECTRUM_MAX_HZ = 50.0  # Hz, the spectra are drawn up to this or the Nyquist frequency, whichever is lower


def identify_to_dir(spec: IdentifySpec, out_dir: Path, *, progress: Callable[[str], None] | None = None) -> dict:
    """Fit ``spec`` and write its outputs to ``out_dir``; returns the summary (fit.json's contents).

    An interrupted fit (Ctrl-C) keeps ``out_dir/identify_checkpoint.json`` (a rerun resumes from it),
    writes nothing else and re-raises KeyboardInterrupt.
    """
    say = progress or (lambda line: None)
    problem = IdentifyProblem.from_spec(spec)

    n_records = sum(r.role == "fit" for r in spec.records)  # the records each of the fit's simulations runs

    def report_iteration(entry: IterationLog) -> None:
        simulations = entry.nfev * n_records
        say(f"  iteration {entry.iteration:3d}: |r|^2 = {entry.cost:.6g}, {simulations} simulations, {entry.elapsed_s:.1f} s")

    def report_start(k: int, r) -> None:
        done = "its run diverges: no fit" if r is None else (
            f"|r|^2 = {r.cost:.6g}, {r.n_iterations} iterations, {r.nfev * n_records} simulations, {r.wall_time_s:.1f} s"
        )  # fmt: skip
        say(f"  start {k}/{spec.starts}: {done}")

    result, starts = fit_starts(problem, checkpoint=out_dir / CHECKPOINT, progress=report_iteration, on_start=report_start)
    if not result.prefit["applied"]:
        say(f"  modal pre-fit skipped: {result.prefit['reason']}")
    # the runs through the validation windows and the held-out records: once, after the fit
    nominal_runs = problem.runs(result.nominal, through="end")
    fitted_runs = problem.runs(result.values, through="end")
    nominal = problem.predicted(result.nominal, nominal_runs)
    fitted = problem.predicted(result.values, fitted_runs)
    stats = statistics(problem, result, problem.residual_parts(fitted))
    say("  checking the fit's discretization against tight adaptive steps")
    check = discretization_check(problem, result, fitted_runs)
    warnings = _warnings(stats, check, result, starts)
    fitted_arm = problem.arm_params(result.values)
    parameters = _parameters(spec, result, stats)
    units = {name: spec.units.get(name) or signal_unit(name) for name in spec.sensors}
    summary = {
        "parameters": parameters,
        "statistics": {k: v for k, v in stats.items() if k != "parameters"},
        "fit": _fit_summary(result, n_records),
        "prefit": result.prefit,
        "multistart": starts,
        "simulation": {"dt": spec.stepping.dt, "order": spec.stepping.order},
        "units": units,
        "noise_source": problem.noise_source,
        "noise": [
            {"record": rec.record.name, "signal": name, "noise": level, "source": source[name]}
            for rec, sigma, source in zip(spec.records, problem.sigma, problem.noise_sources, strict=True)
            for name, level in sigma.items()
        ],
        "residual_rms": {w: rms_by_signal(problem, fitted, window=w) for w in ("fit", "validation")},
        "residual_rms_nominal": {w: rms_by_signal(problem, nominal, window=w) for w in ("fit", "validation")},
        "discretization_check": check,
        "records": _records(spec),
        "warnings": warnings,
        "provenance": provenance(integrator=resolved_stepping(ArmModel.from_params(fitted_arm), spec.stepping)),
    }
    figures = _figures(spec, nominal, fitted)
    write_figures(out_dir, figures)
    models = (
        "\n# The sensor models, fitted with the arm: what the rig logs of each model signal (flexarm identify and\n"
        "# flexarm predict read them; the other commands skip them)" + sensor_models_toml(problem.sensors(result.values), units)
    )
    identified = arm_to_toml(fitted_arm, header=_toml_header(spec, result, parameters)) + models
    write_text_atomic(out_dir / "identified.toml", identified)
    write_text_atomic(out_dir / "fit.json", json.dumps(summary, indent=1, default=json_default))
    write_text_atomic(out_dir / "report.md", report_markdown(summary, sorted(figures)))
    (out_dir / CHECKPOINT).unlink(missing_ok=True)
    return summary


def _fit_summary(result, n_records: int) -> dict:
    """fit.json's fit: how the optimizer fared, in simulations (runs of one record) and iterations."""
    return {
        "status": result.status,
        "message": result.message,
        "simulations": result.nfev * n_records,
        "iterations": result.n_iterations,
        "cost_start": result.cost_start,
        "cost": result.cost,
        "wall_time_s": result.wall_time_s,
        "log": [
            {"iteration": e.iteration, "cost": e.cost, "simulations": e.nfev * n_records, "elapsed_s": e.elapsed_s}
            for e in result.log
        ],
    }


def _warnings(stats: dict, check: dict, result, starts: dict | None) -> list[str]:
    """What the fit's user should know: unidentifiable parameters, residuals not white, a step-size bias,
    distinct minima of the multi-start, no convergence."""
    warnings = []
    for p in stats["parameters"]:
        if not p["identifiable"]:
            warnings.append(f"{p['key']} is unidentifiable from these records: {'; '.join(p['reasons'])}")
    if not stats["white"]:
        worst = max(stats["whiteness"], key=lambda w: abs(w["lag1_autocorrelation"]))
        warnings.append(
            f"the residuals are not white ({worst['record']} {worst['signal']}: lag-1 autocorrelation "
            f"{worst['lag1_autocorrelation']:.3f}, variance {worst['variance_over_noise']:.3g} in noise units): "
            "model error or coloured noise; the white-noise standard errors understate the uncertainty, "
            "read the HAC ones"
        )
    for d in check["parameters"]:
        if abs(d["shift_over_se"]) > SHIFT_LIMIT:
            warnings.append(
                f"the fit's fixed steps move {d['key']} by {d['shift_over_se']:+.2g} standard errors "
                f"(beyond {SHIFT_LIMIT}): lower simulation.dt"
            )
    if starts is not None and len(starts["minima"]) > 1:
        verdict = (
            "the best two are statistically indistinguishable"
            if starts["best_two_indistinguishable"]
            else "the best is clearly lower"
        )
        costs = ", ".join(f"{m['cost']:.6g}" for m in starts["minima"])
        stopped = [r["start"] for r in starts["runs"] if r["status"] != "converged"]
        unfinished = f"; starts {stopped} stopped at max_iterations, not at a minimum" if stopped else ""
        warnings.append(
            f"{len(starts['minima'])} distinct minima from {len(starts['runs'])} starts (costs {costs}): {verdict}{unfinished}"
        )
    if result.status != "converged":
        warnings.append(f"the fit did not converge ({result.message}): raise fit.max_iterations")
    return warnings


def _parameters(spec: IdentifySpec, result, stats: dict) -> list[dict]:
    """fit.json's parameters: the statistics of each, with its nominal and start values and bounds."""
    parameters = []
    for p, par, s, n0 in zip(stats["parameters"], spec.parameters, result.start, result.nominal, strict=True):
        parameters.append({**p, "nominal": float(n0), "start": float(s), "lower": par.lower, "upper": par.upper, "log": par.log})
    return parameters


def _records(spec: IdentifySpec) -> list[dict]:
    """fit.json's records: each one's file, rate, inputs, windows and cleaning notes."""
    return [
        {
            "name": r.record.name,
            "path": str(r.record.path),
            "rate_hz": r.record.rate_hz,
            "inputs": r.inputs,
            "role": r.role,
            "fit_window": r.fit_window,
            "validation_window": r.validation_window,
            "notes": list(r.record.notes),
        }
        for r in spec.records
    ]


def _toml_header(spec: IdentifySpec, result, parameters: list[dict]) -> str:
    """identified.toml's header comment: where the arm came from, each parameter with its standard error."""
    return (
        f"Arm identified by flexarm identify ({result.status}) from {', '.join(r.record.name for r in spec.records)}.\n"
        + "\n".join(
            f"{p['key']} = {p['value']:.6g} +- {p['standard_error']:.2g}{'' if p['identifiable'] else ' (UNIDENTIFIABLE)'}"
            for p in parameters
        )
    )


def _figures(spec: IdentifySpec, nominal: list, fitted: list) -> dict:
    """Per record, the measured, nominal and fitted signals overlaid, and their spectra over the fit window
    (a held-out record's: over its validation window)."""
    figures = {}
    for i, (rec, nom, fi) in enumerate(zip(spec.records, nominal, fitted, strict=True), start=1):
        r = rec.record
        title = f"{r.name}: measured, nominal and fitted model"
        figures[f"record{i}_signals.png"] = plot_overlays(
            r.t, r.signals, nom, fi, fit_window=rec.fit_window, validation_window=rec.validation_window, title=title
        )
        window = rec.fit_window or rec.validation_window
        assert window is not None  # config: a held-out record has a validation window
        sl = window_slice(r, window, what=f"{rec.role} window")
        spectra = {}
        for name in fi:
            spectra[name] = {
                label: spectrum(r.t[sl], y[sl])
                for label, y in (("measured", r.signals[name]), ("nominal model", nom[name]), ("fitted model", fi[name]))
            }
        f_max = min(0.5 * r.rate_hz, _SPECTRUM_MAX_HZ)
        figures[f"record{i}_spectra.png"] = plot_spectra(
            spectra, title=f"{r.name}: amplitude spectra, {rec.role} window", f_max=f_max
        )
    return figures
