"""The report of ``flexarm validate``: figures (PNG) and ``report.md`` from a ``ValidationReport``.

Plotting and markdown only: every number comes from ``validation.run_validation``.
Everything is rendered before the first file is written, and each file is
written atomically, so a failed run leaves no partial report.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from flexarm_pin.core import provenance
from flexarm_pin.core.fileio import write_bytes_atomic, write_text_atomic
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.params import DISCRETIZATIONS
from flexarm_pin.validation import (
    HALF_CIRCLE,
    NO_PAYLOAD,
    RULE_RODS_PER_WAVELENGTH,
    SMOKE_RUN,
    ValidationReport,
)

STYLES = {"paper": "--", "second_order": "-"}
MARKERS = {"paper": "s", "second_order": "o"}


def _png(fig) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buffer.getvalue()


def _guides(ax, x, y0, orders=(1, 2)) -> None:
    """Reference slopes n^-p through (x[0], y0)."""
    x = np.asarray(x, dtype=float)
    for p in orders:
        ax.loglog(x, y0 * (x / x[0]) ** -p, ":", color="0.6", lw=1)
        ax.annotate(f"$n^{{-{p}}}$", (x[-1], y0 * (x[-1] / x[0]) ** -p), color="0.4", fontsize=8)


def _frequency_convergence(plt, report: ValidationReport):
    """Clamped-free frequency errors against the rod count, without and with a tip body."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for ax, with_payload in zip(axes, (False, True), strict=True):
        for study in report.frequencies:
            if (study.payload != NO_PAYLOAD) != with_payload:
                continue
            for k in range(study.relative_error.shape[1]):
                ax.loglog(
                    study.segments,
                    100 * np.abs(study.relative_error[:, k]),
                    STYLES[study.discretization],
                    marker=MARKERS[study.discretization],
                    color=f"C{k}",
                    label=f"{study.discretization}, mode {k + 1}",
                )
        _guides(ax, report.frequencies[0].segments, 20.0)
        ax.set_xlabel("rods n")
        ax.set_title("tip mass 0.1 kg, inertia 0.005 kg m$^2$" if with_payload else "no tip body")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|f / f_Euler-Bernoulli - 1|, %")
    axes[1].legend(fontsize=7)
    return fig


def _rods_per_wavelength(plt, report: ValidationReport):
    """Frequency errors against rods per wavelength, the 13-rod rule and the chain's dispersion."""
    fig, ax = plt.subplots(figsize=(6, 4.2))
    for study in report.frequencies:
        if study.payload != NO_PAYLOAD:
            continue
        for k in range(study.relative_error.shape[1]):
            ax.loglog(
                study.rods_per_wavelength[:, k],
                100 * np.abs(study.relative_error[:, k]),
                STYLES[study.discretization],
                marker=MARKERS[study.discretization],
                color=f"C{k}",
                label=f"{study.discretization}, mode {k + 1}",
            )
    ax.axvline(RULE_RODS_PER_WAVELENGTH, color="k", lw=1)
    ax.axhline(100 * abs(report.wavelength[0].dispersion_error), color="0.5", lw=1, ls=":")
    ax.set_xlabel("rods per wavelength, 2 pi n / (beta L)")
    ax.set_ylabel("|frequency error|, %")
    ax.set_title("no tip body; vertical: 13 rods per wavelength")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _elastica_convergence(plt, report: ValidationReport):
    """Tip errors of the large static deflections against the rod count."""
    fig, ax = plt.subplots(figsize=(6.5, 4.2))
    for comparison in report.tip_force + report.end_moment:
        label = (
            f"P L^2/EI = {comparison.loads[0]:g}"
            if comparison.kind == "tip_force"
            else f"M L/EI = {comparison.loads[0] / np.pi:g} pi"
        )
        ax.loglog(
            comparison.segments,
            100 * comparison.tip_error,
            STYLES[comparison.discretization],
            marker=MARKERS[comparison.discretization],
            label=f"{comparison.discretization}, {label}",
        )
    _guides(ax, report.tip_force[0].segments, 10.0)
    ax.set_xlabel("rods n")
    ax.set_ylabel("|tip - elastica tip| / L, %")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return fig


def _elastica_shapes(plt, report: ValidationReport):
    """The deflected shapes over the elastica's, at the reference rod count."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.6))
    n_ref = report.settings.reference_segments
    for comparison in report.tip_force:
        i = list(comparison.segments).index(n_ref)
        axes[0].plot(*comparison.exact_shapes[i].T, "k-", lw=2.5, alpha=0.25)
        axes[0].plot(*comparison.shapes[i].T, STYLES[comparison.discretization], lw=1)
    for comparison in report.moment_sweep:
        for shape, exact in zip(comparison.shapes, comparison.exact_shapes, strict=True):
            axes[1].plot(*exact.T, "k-", lw=2.5, alpha=0.25)
            axes[1].plot(*shape.T, STYLES[comparison.discretization], lw=1)
    axes[0].set_title(f"tip force P L^2/EI = 1, 3, 10, {n_ref} rods")
    axes[1].set_title(f"end moment up to M = pi EI / L, {n_ref} rods")
    for ax in axes:
        ax.set_aspect("equal")
        ax.set_xlabel("x, m")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("y, m")
    axes[1].plot([], [], "k-", lw=2.5, alpha=0.25, label="elastica")
    for d, style in STYLES.items():
        axes[1].plot([], [], style, color="k", lw=1, label=d)
    axes[1].legend(fontsize=8)
    return fig


def _energy_balance(plt, report: ValidationReport):
    """The energy terms of the simulated motion, and the residual against the fixed step."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    balance = report.energy.adaptive
    stored = balance.kinetic - balance.kinetic[0] + balance.elastic - balance.elastic[0]
    for values, label in (
        (balance.motor_work, "motor work"),
        (balance.cogging_work, "cogging work"),
        (balance.kinetic, "kinetic"),
        (balance.elastic, "elastic"),
        (balance.damping, "damper dissipation"),
        (balance.friction, "friction dissipation"),
    ):
        axes[0].plot(balance.t, values, label=label)
    spent = stored + balance.damping + balance.friction - balance.cogging_work
    axes[0].plot(balance.t, spent, "k:", label="stored + dissipated - cogging work")
    axes[0].set_xlabel("t, s")
    axes[0].set_ylabel("J")
    axes[0].set_title("paper's linear case, default integrator")
    axes[0].legend(fontsize=7)
    axes[0].grid(True, alpha=0.3)
    steps = report.energy.steps
    residuals = np.array([e.relative_residual for e in report.energy.fixed])
    axes[1].loglog(steps, 100 * residuals, "o-", label="fixed step: max |residual| / exchanged")
    axes[1].loglog(steps, 100 * residuals[0] * (steps / steps[0]) ** 2, ":", color="0.6", label="dt^2")
    axes[1].axhline(100 * balance.relative_residual, color="C1", label=f"adaptive, tol = {report.energy.tol:g} m")
    axes[1].set_xlabel("integration step = sample spacing, s")
    axes[1].set_ylabel("%")
    axes[1].legend(fontsize=8)
    axes[1].grid(True, which="both", alpha=0.3)
    return fig


def _paper_arm_modes(plt, report: ValidationReport):
    """The paper arm's lowest mode shapes, motors locked and free."""
    n_ref = report.settings.reference_segments
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    modes = report.paper_arm[0]
    for ax, shapes, result, title in (
        (axes[0], modes.locked_deflections, modes.locked, "motors locked"),
        (axes[1], modes.free_deflections, modes.free, "motors free"),
    ):
        for k in range(min(3, shapes.shape[1])):
            w = shapes[:, k] / np.max(np.abs(shapes[:, k]))
            ax.plot(modes.x, w, label=f"{result.frequencies_hz[k]:.3f} Hz")
        ax.set_title(f"paper's 2 x {n_ref} arm, {title}")
        ax.set_xlabel("x along the straight arm, m")
        ax.legend(fontsize=8)
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("transverse deflection (normalized)")
    return fig


FIGURES = {  # file name -> the function that draws it
    "frequency_convergence.png": _frequency_convergence,
    "rods_per_wavelength.png": _rods_per_wavelength,
    "elastica_convergence.png": _elastica_convergence,
    "elastica_shapes.png": _elastica_shapes,
    "energy_balance.png": _energy_balance,
    "paper_arm_modes.png": _paper_arm_modes,
}


def figures(report: ValidationReport) -> dict[str, bytes]:
    """Render every figure of the report: file name -> PNG bytes."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return {name: _png(draw(plt, report)) for name, draw in FIGURES.items()}


def _hz(frequencies) -> str:
    return ", ".join(f"{f:.4f}" for f in frequencies)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _checks_section(report: ValidationReport) -> list[str]:
    """The title, the introduction and the table of checks against their bands."""
    return [
        "# flexarm_pin validation report",
        "",
        "Regenerate with `flexarm validate -o DIR` (or `python scripts/validate.py -o DIR`). "
        "The two discretizations are described in `docs/model.md`: `paper` (the first rod rides "
        "rigidly on the hub, eqs. 1-2 and 9) and `second_order` (a clamp spring 2 EI / eta between "
        "the hub and the first rod). Single-link cases: the paper's link (L = 0.5 m, EI = 6.66 N m^2, "
        "m = 0.3925 kg) with its motor locked (hub clamped).",
        "",
        "## Checks against their bands",
        "",
        _table(
            ["check", "measured", "band", "band's sizes", "result", "note"],
            [
                [
                    c.name,
                    f"{c.measured:.4g} {c.unit}".strip(),
                    f"[{c.lower:g}, {c.upper:g}]",
                    c.sizes,
                    "**FAIL**" if c.result == "FAIL" else c.result,
                    c.note,
                ]
                for c in report.checks
            ],
        ),
        "",
        "Each band is meant for the sizes beside it (the defaults of `flexarm validate`); a run at other "
        f'sizes is a smoke run and says "{SMOKE_RUN}" instead of judging. '
        "A failed band is reported as measured, not tuned; `docs/model.md` explains the known ones.",
        "",
        "## Clamped-free frequencies against Euler-Bernoulli",
        "",
        "Relative error f_chain / f_beam - 1 in %, motor locked; the beam's frequency equation is "
        "solved exactly (`beam_theory.cantilever_modes`). Fitted order: least squares of log|error| "
        "on log n over all rod counts; local order: between the last two.",
        "",
    ]


def _frequency_section(report: ValidationReport) -> list[str]:
    """The clamped-free frequencies against Euler-Bernoulli, one table per study."""
    parts = []
    for study in report.frequencies:
        payload = "no tip body" if study.payload == NO_PAYLOAD else "tip mass 0.1 kg, tip inertia 0.005 kg m^2"
        K = study.relative_error.shape[1]
        rows = [[str(n)] + [f"{100 * e:+.5f}" for e in row] for n, row in zip(study.segments, study.relative_error, strict=True)]
        rows.append(["fitted order"] + [f"{p:.3f}" for p in study.order])
        rows.append(["local order"] + [f"{p:.3f}" for p in study.local_order[-1]])
        parts += [
            f"**{study.discretization}, {payload}** (Euler-Bernoulli: "
            + ", ".join(f"{f:.5f}" for f in study.reference_hz)
            + " Hz)",
            "",
            _table(["rods"] + [f"mode {k + 1}, %" for k in range(K)], rows),
            "",
        ]
    return parts


def _wavelength_section(report: ValidationReport) -> list[str]:
    """The 13 rods per wavelength rule, mode by mode."""
    parts = ["![frequency convergence](frequency_convergence.png)", "", "### 13 rods per wavelength", ""]
    rule = report.wavelength[0]
    parts += [
        f"Mode k has wavelength 2 pi L / (beta_k L); each mode is computed with the fewest rods giving at "
        f"least {rule.rods_per_wavelength:g} rods per wavelength (no tip body). Inside a uniform chain the "
        f"error at {rule.rods_per_wavelength:g} rods per wavelength would be {100 * rule.dispersion_error:+.2f} % "
        f"(dispersion of the fourth difference); the clamp and the free end add to it.",
        "",
        _table(
            ["discretization", "mode", "rods", "rods per wavelength", "error, %"],
            [
                [w.discretization, str(k + 1), str(n), f"{r:.2f}", f"{100 * e:+.3f}"]
                for w in report.wavelength
                for k, (n, r, e) in enumerate(zip(w.segments, w.actual_rods_per_wavelength, w.relative_error, strict=True))
            ],
        ),
        "",
        "![rods per wavelength](rods_per_wavelength.png)",
        "",
    ]
    return parts


def _elastica_section(report: ValidationReport) -> list[str]:
    """The large static deflections against the elastica: tip force, end moment, the moment sweep."""
    n_ref = report.settings.reference_segments
    parts = [
        "## Large static deflection against the elastica",
        "",
        "Motor locked; dead tip force along -y (`beam_theory.elastica_tip_force`, elliptic integrals) "
        "and end couple (`beam_theory.elastica_end_moment`, a circular arc); Newton with continuation "
        "in the load (`statics.static_equilibrium`). Error: |tip - exact tip| / L in %.",
        "",
    ]
    cases = report.tip_force + report.end_moment
    segments = cases[0].segments
    header = ["discretization", "load"] + [f"n = {n}" for n in segments] + ["fitted order"]
    rows = []
    for c in cases:
        load = f"P L^2/EI = {c.loads[0]:g}" if c.kind == "tip_force" else f"M L/EI = {c.loads[0] / np.pi:g} pi"
        rows.append([c.discretization, load] + [f"{100 * e:.5f}" for e in c.tip_error] + [f"{c.order:.3f}"])
    parts += [_table(header, rows), "", "![elastica convergence](elastica_convergence.png)", ""]
    parts += [
        f"End moment up to the half circle (M = pi EI / L), {n_ref} rods:",
        "",
        _table(
            ["discretization"] + [f"M L/EI = {m / HALF_CIRCLE:g} pi" for m in report.moment_sweep[0].loads],
            [[s.discretization] + [f"{100 * e:.5f} %" for e in s.tip_error] for s in report.moment_sweep],
        ),
        "",
        "![elastica shapes](elastica_shapes.png)",
        "",
    ]
    return parts


def _energy_section(report: ValidationReport) -> list[str]:
    """The energy balance of the simulated motion, fixed steps and adaptive."""
    n_ref = report.settings.reference_segments
    adaptive_name = f"adaptive, tol {report.energy.tol:g} m, samples every {report.energy.adaptive.dt:g} s"
    return [
        "## Energy balance of a simulated motion",
        "",
        f"The paper's {n_ref}-rod two-link arm driven open loop along the linear case by its rigid torques "
        "tau_0 (eq. 17, `rigid.rigid_torques`), friction (eq. 14) and cogging (eq. 15) on, 1.5 s. "
        "Residual = motor work + cogging work - change of kinetic and elastic energy - damper and friction "
        "dissipation, all integrated from the samples with the trapezoidal rule; exchanged = int sum |u_i w_i| dt. "
        "Fixed steps are sampled at every step; order: of the relative residual between consecutive steps.",
        "",
        _table(
            [
                "integrator",
                "exchanged, J",
                "motor work, J",
                "cogging work, J",
                "damper, J",
                "friction, J",
                "max abs. residual, J",
                "relative",
                "order",
            ],
            [
                [
                    name,
                    f"{e.exchanged:.5f}",
                    f"{e.motor_work[-1]:.5f}",
                    f"{e.cogging_work[-1]:.5f}",
                    f"{e.damping[-1]:.5f}",
                    f"{e.friction[-1]:.5f}",
                    f"{np.max(np.abs(e.residual)):.3e}",
                    f"{100 * e.relative_residual:.5f} %",
                    order,
                ]
                for name, e, order in [
                    (f"fixed step {e.dt:g} s", e, "" if k == 0 else f"{report.energy.orders[k - 1]:.2f}")
                    for k, e in enumerate(report.energy.fixed)
                ]
                + [(adaptive_name, report.energy.adaptive, "")]
            ],
        ),
        "",
        "![energy balance](energy_balance.png)",
        "",
    ]


def _paper_arm_section(report: ValidationReport) -> list[str]:
    """The paper arm's lowest natural frequencies, motors locked and free."""
    n_ref = report.settings.reference_segments
    return [
        f"## The paper's 2 x {n_ref} arm",
        "",
        "Lowest natural frequencies about the straight configuration (`modes.natural_modes`), Hz.",
        "",
        _table(
            ["discretization", "motors locked", "motors free"],
            [
                [d, _hz(m.locked.frequencies_hz), _hz(m.free.frequencies_hz)]
                for d, m in zip(DISCRETIZATIONS, report.paper_arm, strict=True)
            ],
        ),
        "",
        "![paper arm modes](paper_arm_modes.png)",
        "",
    ]


def markdown(report: ValidationReport) -> str:
    """The report text; figures are referenced by the names of ``figures``."""
    parts = [
        *_checks_section(report),
        *_frequency_section(report),
        *_wavelength_section(report),
        *_elastica_section(report),
        *_energy_section(report),
        *_paper_arm_section(report),
        *provenance.markdown(provenance.provenance(integrator=report.energy.integrator)),
    ]
    return "\n".join(parts)


def check_directory(directory: Path) -> None:
    """A ConfigError unless ``directory`` is a directory or does not exist yet."""
    if directory.exists() and not directory.is_dir():
        raise ConfigError(f"{directory} exists and is not a directory")


def write_report(report: ValidationReport, directory: str | Path) -> None:
    """Write ``report.md`` and its figures into ``directory`` (created if needed)."""
    directory = Path(directory)
    check_directory(directory)
    text = markdown(report)
    images = figures(report)
    for name, data in images.items():
        write_bytes_atomic(directory / name, data)
    write_text_atomic(directory / "report.md", text)
