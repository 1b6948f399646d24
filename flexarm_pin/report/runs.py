"""Figures of the paper's section 3, drawn from saved runs (last stage, beside the replay).

parameters -> URDF -> model -> torques and controllers -> integrator -> results -> report (this module)

Every function takes ``RunResult`` objects (as saved by ``flexarm paper``) and
never simulates.  Matplotlib is used through ``matplotlib.figure.Figure``
(no pyplot, no global backend), so that this works headless.

Equivalents of the paper's figures (linear case / parabolic case):

* ``plot_reference_torques``: Figs. 2 / 3, rigid torques tau_0 and corrections;
* ``plot_stroboscopic``: Figs. 4 / 6, arm shapes, link-end paths and the desired path;
* ``plot_applied_torques``: Figs. 5 / 7, applied torques and relative tip error;
* ``plot_tip_errors``: Fig. 8 (the plain-PD baseline), or several runs compared.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.simulation.results import RunResult

PAPER_ERROR_LIMIT = 0.045  # the paper's bound on the relative tip error of pre-shaped + PD (section 3)
MOTOR_COLORS = ("tab:blue", "tab:orange", "tab:green", "tab:red")
LINK_COLORS = ("tab:blue", "tab:green", "tab:purple", "tab:brown")
FIGURE_DPI = 130


def _percent(run: RunResult) -> np.ndarray:
    return 100.0 * run.relative_tip_error()


def plot_reference_torques(open_loop: RunResult) -> Figure:
    """Figs. 2 / 3: (a) rigid torques tau_0, (b) the corrections w(t) sum_h a_h p_h (eq. 17).

    ``open_loop.meta["tau_rigid"]`` (K, N) holds tau_0; the correction is the
    run's torque minus it.
    """
    if "tau_rigid" not in open_loop.meta:
        raise ConfigError("the open-loop run lacks meta['tau_rigid'] (write it with flexarm paper)")
    tau0 = np.asarray(open_loop.meta["tau_rigid"], dtype=float)
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    for i in range(tau0.shape[1]):
        color = MOTOR_COLORS[i % len(MOTOR_COLORS)]
        ax_a.plot(open_loop.t, tau0[:, i], color=color, label=rf"$\tau_{{0{i + 1}}}$")
        ax_b.plot(open_loop.t, open_loop.u[:, i] - tau0[:, i], color=color, label=rf"correction {i + 1}")
    ax_a.set(title="(a) rigid reference torques", xlabel="t [s]", ylabel="torque [N m]")
    ax_b.set(title="(b) optimal corrections", xlabel="t [s]", ylabel="torque [N m]")
    for ax in (ax_a, ax_b):
        ax.grid(alpha=0.3)
        ax.legend()
    return fig


def plot_stroboscopic(run: RunResult, *, shapes: int = 9, arm: ArmModel | None = None, data=None) -> Figure:
    """Figs. 4 / 6: arm shapes at ``shapes`` evenly spaced times (stamped at the tip), the link-end paths, the desired path.

    The shapes come from ``run.q`` through the forward kinematics of the run's
    URDF (``arm``, if given, must be that arm: it saves building a second model;
    ``data``, its scratch Data, saves building a large one).  A run saved without
    every joint (``RunResult.save_mode`` "ends" or "signals") is drawn as straight
    chords from each link's start to its end, which the title says.
    """
    if isinstance(shapes, bool) or not isinstance(shapes, int) or shapes < 2:
        raise ConfigError(f"shapes must be an integer >= 2, got {shapes!r}")
    arm = ArmModel.from_urdf(run.urdf) if arm is None else arm
    if arm.urdf != run.urdf:
        raise ConfigError("arm is not the run's arm (their URDFs differ)")
    fig = Figure(figsize=(6.4, 5.6), layout="constrained")
    ax = fig.subplots()
    data = arm.create_data() if data is None else data
    for j, k in enumerate(np.linspace(0, len(run.t) - 1, shapes).round().astype(int)):
        alpha = 0.25 + 0.75 * j / (shapes - 1)
        chords = np.vstack([np.zeros((1, 2)), run.ends[k]])  # base, then every link's end
        links = arm.link_nodes(run.q[k], data) if run.q is not None else [chords[i : i + 2] for i in range(len(chords) - 1)]
        for i, nodes in enumerate(links):
            ax.plot(nodes[:, 0], nodes[:, 1], color=LINK_COLORS[i % len(LINK_COLORS)], alpha=alpha, lw=1.6)
        stamp = (nodes[-1, 0], nodes[-1, 1])  # the tip of this shape
        ax.annotate(f"{run.t[k]:.2f} s", stamp, xytext=(4, 4), textcoords="offset points", fontsize=7, alpha=alpha)
    n = run.ends.shape[1]
    for i in range(n):
        label = "tip" if i == n - 1 else f"end of link {i + 1}"
        ax.plot(run.ends[:, i, 0], run.ends[:, i, 1], color="tab:red" if i == n - 1 else "tab:olive", lw=1.0, label=label)
    if run.ends_desired is not None:
        tip = run.ends_desired[:, -1]
        ax.plot(tip[:, 0], tip[:, 1], "k--", lw=1.2, label="desired tip path")
        ax.plot(*tip[0], "ko", mfc="none", ms=9, label="start")
        ax.plot(*tip[-1], "k*", ms=12, label="end")
    ax.plot(0.0, 0.0, "ks", ms=6)
    title = f"stroboscopic motion, {shapes} shapes"
    if run.q is None:
        title += f'\n(straight link chords: saved with save = "{run.save_mode}")'
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title=title)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig


def plot_applied_torques(run: RunResult, *, limit: float | None = PAPER_ERROR_LIMIT) -> Figure:
    """Figs. 5 / 7: (a) applied motor torques, (b) relative tip error with the paper's 4.5 % line."""
    fig = Figure(figsize=(9, 3.6), layout="constrained")
    ax_a, ax_b = fig.subplots(1, 2)
    for i in range(run.u.shape[1]):
        ax_a.plot(run.t, run.u[:, i], color=MOTOR_COLORS[i % len(MOTOR_COLORS)], label=rf"$\tau_{i + 1}$")
    ax_a.set(title="(a) applied torques", xlabel="t [s]", ylabel="torque [N m]")
    ax_a.legend()
    ax_b.plot(run.t, _percent(run), color="tab:red", label="pre-shaped + PD")
    if limit is not None:
        ax_b.axhline(100.0 * limit, color="k", ls=":", label=f"paper: {100 * limit:g} %")
    ax_b.set(title="(b) relative tip error", xlabel="t [s]", ylabel=r"$|e_{tip}| / (\ell_1 + \ell_2)$ [%]")
    ax_b.legend()
    for ax in (ax_a, ax_b):
        ax.grid(alpha=0.3)
    return fig


def plot_tip_errors(runs: Mapping[str, RunResult], *, limit: float | None = None, title: str = "relative tip error") -> Figure:
    """Relative tip error over time of one or more labelled runs (Fig. 8 for the plain-PD baseline)."""
    if not runs:
        raise ValueError("plot_tip_errors needs at least one run")
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    for label, run in runs.items():
        ax.plot(run.t, _percent(run), label=label)
    if limit is not None:
        ax.axhline(100.0 * limit, color="k", ls=":", label=f"paper: {100 * limit:g} %")
    ax.set(title=title, xlabel="t [s]", ylabel=r"$|e_{tip}| / (\ell_1 + \ell_2)$ [%]")
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


def save_figure(fig: Figure, path: str | Path) -> None:
    """Write ``fig`` as PNG atomically (no partial file on error)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=FIGURE_DPI)
    write_bytes_atomic(path, buffer.getvalue())


def write_case_figures(
    out_dir: str | Path, *, open_loop: RunResult, preshaped_pd: RunResult, pd: RunResult, arm: ArmModel | None = None, data=None
) -> dict[str, str]:
    """The figures of one paper case as PNG files in ``out_dir`` (``arm``, ``data`` as in ``plot_stroboscopic``).

    Returns
    -------
    dict
        File name -> what it shows (with the paper's figure numbers).
    """
    out_dir = Path(out_dir)
    figures = {
        "reference_torques.png": (plot_reference_torques(open_loop), "rigid torques and corrections (Figs. 2 / 3)"),
        "stroboscopic.png": (
            plot_stroboscopic(preshaped_pd, arm=arm, data=data),
            "stroboscopic motion, pre-shaped + PD (Figs. 4 / 6)",
        ),
        "applied_torques_tip_error.png": (
            plot_applied_torques(preshaped_pd),
            "applied torques and relative tip error, pre-shaped + PD (Figs. 5 / 7)",
        ),
        "pd_tip_error.png": (
            plot_tip_errors({"plain PD": pd}, title="relative tip error, plain collocated PD"),
            "relative tip error of the plain-PD baseline (Fig. 8)",
        ),
        "tip_errors.png": (
            plot_tip_errors(
                {"pre-shaped + PD": preshaped_pd, "open loop (no disturbances)": open_loop, "plain PD": pd},
                limit=PAPER_ERROR_LIMIT,
                title="relative tip error, all three runs",
            ),
            "relative tip errors of the three runs compared",
        ),
    }
    for name, (fig, _) in figures.items():
        save_figure(fig, out_dir / name)
    return {name: what for name, (_, what) in figures.items()}


def plot_mode_shapes(arm: ArmModel, modes, damping: np.ndarray | None = None) -> Figure:
    """Transverse deflection along the straight arm of each natural mode (``modes.NaturalModes``).

    Each shape is scaled to a largest deflection of 1; the legend gives f (Hz) and,
    if given, the damping ratio.
    """
    from flexarm_pin.model.modes import mode_deflections

    x, w = mode_deflections(arm, modes.shapes)
    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot()
    for k in range(w.shape[1]):
        label = f"mode {k + 1}: {modes.frequencies_hz[k]:.4g} Hz"
        if damping is not None:
            label += f", zeta = {damping[k]:.3g}"
        ax.plot(x, w[:, k] / np.max(np.abs(w[:, k])), marker=".", markersize=3, label=label)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("position along the straight arm, m")
    ax.set_ylabel("transverse deflection (scaled)")
    ax.set_title(f"mode shapes, motors {modes.motors}")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig
