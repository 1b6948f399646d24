"""Figures and markdown of an identification (``flexarm identify``): never simulates.

fit (identify) -> measured, nominal-model and fitted-model signals -> overlays, spectra, report.md
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.core.provenance import markdown as provenance_markdown

FIGURE_DPI = 110


def _save(fig: Figure, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=FIGURE_DPI)
    write_bytes_atomic(path, buf.getvalue())


def plot_overlays(
    t, measured: Mapping, nominal: Mapping, fitted: Mapping, *, fit_window, validation_window, title: str
) -> Figure:
    """One axis per signal: measured, nominal-model and fitted-model readings against time, windows shaded."""
    names = list(fitted)
    fig = Figure(figsize=(9, 2.3 * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=True):
        k = len(fitted[name])
        ax.plot(t[:k], measured[name][:k], color="0.7", lw=2.4, label="measured")  # a band under the models
        ax.plot(t[:k], nominal[name], "--", color="tab:orange", lw=1.0, label="nominal model")
        ax.plot(t[:k], fitted[name], color="tab:blue", lw=1.0, label="fitted model")
        if fit_window is not None:
            ax.axvspan(*fit_window, color="tab:green", alpha=0.08, label="fit window")
        if validation_window is not None:
            ax.axvspan(*validation_window, color="tab:purple", alpha=0.08, label="validation window")
        ax.set_ylabel(name)
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    return fig


def plot_prediction(t, measured: Mapping, predicted: Mapping, *, units: Mapping[str, str], title: str) -> Figure:
    """One axis per signal: the measured record and the identified model's prediction against time."""
    names = list(predicted)
    fig = Figure(figsize=(9, 2.3 * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for ax, name in zip(axes, names, strict=True):
        k = len(predicted[name])
        ax.plot(t[:k], measured[name][:k], color="0.7", lw=2.4, label="measured")
        ax.plot(t[:k], predicted[name], color="tab:blue", lw=1.0, label="predicted")
        ax.set_ylabel(f"{name} ({units[name]})" if units.get(name) else name)
    axes[0].legend(loc="upper right", fontsize=7, ncol=2)
    axes[0].set_title(title)
    axes[-1].set_xlabel("t (s)")
    return fig


def plot_spectra(spectra: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]], *, title: str, f_max: float) -> Figure:
    """One axis per signal: amplitude spectra (fit window) of the measured, nominal and fitted readings."""
    names = list(spectra)
    fig = Figure(figsize=(9, 2.3 * len(names) + 0.6), layout="constrained")
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    styles = {"measured": ("0.5", "-"), "nominal model": ("tab:orange", "--"), "fitted model": ("tab:blue", "-")}
    for ax, name in zip(axes, names, strict=True):
        for label, (f, a) in spectra[name].items():
            color, ls = styles[label]
            keep = (f > 0) & (f <= f_max)
            ax.semilogy(f[keep], a[keep], ls, color=color, lw=1.0, label=label)
        ax.set_ylabel(f"|{name}|")
    axes[0].legend(loc="upper right", fontsize=7, ncol=3)
    axes[0].set_title(title)
    axes[-1].set_xlabel("frequency (Hz)")
    return fig


def write_figures(out_dir: Path, figures: dict[str, Figure]) -> None:
    for name, fig in figures.items():
        _save(fig, out_dir / name)


def report_markdown(summary: dict, figures: list[str]) -> str:
    """report.md of a fit: status, parameters with standard errors and verdicts, residuals, figures, provenance."""
    lines = ["# Identification", ""]
    lines += _status_lines(summary)
    lines += _parameter_lines(summary)
    lines += _prefit_lines(summary["prefit"])
    lines += _multistart_lines(summary.get("multistart"))
    lines += _residual_lines(summary)
    lines += _discretization_lines(summary)
    lines += ["", "## Records", ""]
    for r in summary["records"]:
        lines.append(
            f"- {r['name']} ({r['path']}): {r['rate_hz']:g} Hz, inputs {r['inputs']}" + "".join(f"; {n}" for n in r["notes"])
        )
    lines += ["", "## Figures", ""]
    lines += [f"![{f}]({f})" for f in figures]
    lines += ["", *provenance_markdown(summary["provenance"])]
    return "\n".join(lines) + "\n"


def _status_lines(summary: dict) -> list[str]:
    """The fit's status, cost and residual variance, and its warnings."""
    lines = []
    fit = summary["fit"]
    lines += [
        f"Status: **{fit['status']}** ({fit['message']}); {fit['simulations']} simulations, "
        f"{fit['iterations']} iterations, {fit['wall_time_s']:.1f} s.",
        f"Cost |r|^2: start {fit['cost_start']:.6g}, fitted {fit['cost']:.6g}; residual variance "
        f"{summary['statistics']['residual_variance']:.4g} in noise units (1 when the residuals are at the noise level); "
        f"lag-1 autocorrelation {summary['statistics']['lag1_autocorrelation']:.3f} "
        f"({'white' if summary['statistics']['white'] else 'NOT white'}).",
        "",
    ]
    for w in summary["warnings"]:
        lines.append(f"> **warning:** {w}")
    if summary["warnings"]:
        lines.append("")
    return lines


def _parameter_lines(summary: dict) -> list[str]:
    """The parameters' table (white and HAC standard errors, verdicts) and their correlations."""
    th = summary["statistics"]["thresholds"]
    lines = [
        "## Parameters",
        "",
        f"Unidentifiable: relative standard error above {th['max_relative_standard_error']} or |correlation| "
        f"with another parameter above {th['max_abs_correlation']}.",
        "",
        f"Standard errors: white (s^2 (J^T J)^-1, independent residuals) and HAC (Newey-West sandwich, Bartlett "
        f"kernel, {summary['statistics']['hac']['lags']} lags: correlated residuals).",
        "",
        "| parameter | nominal | start | fitted | standard error | relative | HAC standard error | relative | identifiable |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for p in summary["parameters"]:
        verdict = "yes" if p["identifiable"] else "**NO**: " + "; ".join(p["reasons"])
        lines.append(
            f"| `{p['key']}` | {p['nominal']:.6g} | {p['start']:.6g} | {p['value']:.6g} | {p['standard_error']:.3g} "
            f"| {p['relative_standard_error']:.3g} | {p['standard_error_hac']:.3g} | {p['relative_standard_error_hac']:.3g} "
            f"| {verdict} |"
        )
    keys = [p["key"] for p in summary["parameters"]]
    lines += ["", "Correlations:", "", "| | " + " | ".join(f"`{k}`" for k in keys) + " |", "|---" * (len(keys) + 1) + "|"]
    for key, row in zip(keys, summary["statistics"]["correlation"], strict=True):
        lines.append(f"| `{key}` | " + " | ".join("-" if c is None else f"{c:+.3f}" for c in row) + " |")
    return lines


def _prefit_lines(pre: dict) -> list[str]:
    """What the modal pre-fit did, or why it was skipped."""
    lines = ["", "## Modal pre-fit", ""]
    if pre.get("applied"):
        lines.append(
            f"{pre['signal']} of {pre['record']} ({pre['segment']}, "
            f"{pre['segment_s'][0]:.3g} .. {pre['segment_s'][1]:.3g} s): measured {pre['f_measured_hz']:.4g} Hz, "
            f"start model {pre['f_model_hz']:.4g} Hz: EI scaled by {pre['ei_factor']:.4g}."
        )
    else:
        lines.append(f"Not applied: {pre.get('reason', '')}.")
    return lines


def _multistart_lines(starts: dict | None) -> list[str]:
    """The multi-start's distinct minima and the test of the best two (nothing for a single start)."""
    lines: list[str] = []
    if starts:
        lines += ["", "## Multi-start", ""]
        lines.append(
            f"{starts['starts']} starts (the pre-fit start and a Latin hypercube within the bounds, seed {starts['seed']}): "
            f"{len(starts['minima'])} distinct minima."
        )
        stops = "; ".join(f"{r['start']}: {r['status']}, cost {r['cost']:.6g}" for r in starts["runs"])
        lines += ["", f"How each start stopped: {stops}."]
        lines += ["", "| minimum | cost | starts | " + " | ".join(f"`{k}`" for k in starts["keys"]) + " |"]
        lines.append("|---" * (3 + len(starts["keys"])) + "|")
        for i, m in enumerate(starts["minima"], start=1):
            cells = [str(i), f"{m['cost']:.6g}", ", ".join(map(str, m["starts"])), *(f"{v:.6g}" for v in m["values"])]
            lines.append("| " + " | ".join(cells) + " |")
        if starts["cost_gap_over_variance"] is not None:
            verdict = "statistically indistinguishable" if starts["best_two_indistinguishable"] else "distinguishable"
            lines += [
                "",
                f"The best two differ in cost by {starts['cost_gap_over_variance']:.3g} residual variances "
                f"(95 % chi-square quantile {starts['chi2_95']:.3g}): {verdict}.",
            ]
    return lines


def _residual_lines(summary: dict) -> list[str]:
    """Residual RMS per record, signal and window (in the sensor's unit, with the noise's source), and whiteness."""
    lines = [
        "",
        "## Residual RMS",
        "",
        "| record | signal | window | RMS | RMS / noise | noise | noise from |",
        "|---|---|---|---|---|---|---|",
    ]
    sources = {(n["record"], n["signal"]): n["source"] for n in summary["noise"]}
    for window in ("fit", "validation"):
        for r in summary["residual_rms"][window]:
            src = sources[(r["record"], r["signal"])]
            unit = f" {r['unit']}" if r.get("unit") else ""
            cells = [
                r["record"],
                r["signal"],
                window,
                f"{r['rms']:.4g}{unit}",
                f"{r['rms_over_noise']:.3f}",
                f"{r['noise']:.3g}{unit}",
                src,
            ]
            lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Whiteness of the fit window's residuals:", ""]
    lines += ["| record | signal | lag-1 autocorrelation | variance (noise units) | white |", "|---|---|---|---|---|"]
    for w in summary["statistics"]["whiteness"]:
        lines.append(
            f"| {w['record']} | {w['signal']} | {w['lag1_autocorrelation']:.3f} | {w['variance_over_noise']:.3g} "
            f"| {'yes' if w['white'] else '**no**'} |"
        )
    return lines


def _discretization_lines(summary: dict) -> list[str]:
    """The discretization check: the readings' differences and the parameters' shifts under tight steps."""
    lines = ["", "## Discretization of the fit's runs", ""]
    lines += [
        "The fitted arm rerun with tight adaptive steps: the readings' RMS difference in noise levels, and how far",
        "the fit's fixed steps move each parameter, in its standard errors (a bias no standard error covers).",
        "",
    ]
    for d in summary["discretization_check"]["signals"]:
        lines.append(f"- {d['record']} {d['signal']}: RMS difference {d['error_over_noise']:.3g} of the noise level")
    for d in summary["discretization_check"]["parameters"]:
        lines.append(f"- `{d['key']}` moved by {d['shift_over_se']:+.3g} standard errors")
    return lines
