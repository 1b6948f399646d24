"""Figures of any one run, drawn from its saved results (last stage; ``flexarm plot``).

parameters -> URDF -> model -> torques and controllers -> integrator -> results -> report (this module)

``write_run_figures`` writes: the tip path against the desired one, stroboscopic
shapes with time stamps (``runs.plot_stroboscopic``), the motor angles against the
rigid reference of the desired path, the link deflections, the torques, and one
figure per further time series the run holds (``signal_series``: the sensors' signals
``drive_torque``, ``root_moment``, ``tip_acceleration`` and any other (K, ...) array of
the file, e.g. a ``sensor_<name>`` column, beside the joint states), and the links' root
surface strain from the root moment where the run records the links' EI and thickness.  Like
``runs``, it uses ``matplotlib.figure.Figure`` only (headless) and never simulates.
A run saved without every joint (``RunResult.save_mode``) gets the figures its file allows
(``missing_figures`` says which it lacks, and why).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from flexarm_pin.errors import ConfigError
from flexarm_pin.model.arm import ArmModel
from flexarm_pin.report.runs import LINK_COLORS, MOTOR_COLORS, plot_stroboscopic, save_figure
from flexarm_pin.simulation.results import IN_MEMORY, JOINT_FIELDS, NPZ_KEYS, RunResult


def link_deflections(arm: ArmModel, q: np.ndarray, ends: np.ndarray) -> np.ndarray:
    """Transverse offset of every link's end from the straight line of its hub, (K, N), m.

    Measured in the frame of motor i after its rotation (the direction of link i's
    first rod, absolute angle Phi = cumsum(q) at the motor joint), positive to the left.

    Parameters
    ----------
    q : ndarray, (K, nv)
        Joint angles, rad.
    ends : ndarray, (K, N, 2)
        Link ends, m.
    """
    phi = np.cumsum(q, axis=1)[:, arm.motor_v]  # (K, N), absolute hub angles
    starts = np.concatenate([np.zeros_like(ends[:, :1]), ends[:, :-1]], axis=1)
    d = ends - starts
    return np.cos(phi) * d[..., 1] - np.sin(phi) * d[..., 0]


def rigid_motor_angles(ends: np.ndarray) -> np.ndarray:
    """Relative motor angles (eq. 1) of the rigid chain through the given link ends, (K, N), rad."""
    starts = np.concatenate([np.zeros_like(ends[:, :1]), ends[:, :-1]], axis=1)
    d = ends - starts
    absolute = np.unwrap(np.arctan2(d[..., 1], d[..., 0]), axis=0)
    return np.diff(absolute, axis=1, prepend=0.0)


def plot_tip_path(run: RunResult) -> Figure:
    """The tip's path in the plane, against the desired path if the run has one."""
    fig = Figure(figsize=(6.4, 5.0), layout="constrained")
    ax = fig.subplots()
    ax.plot(run.ends[:, -1, 0], run.ends[:, -1, 1], color="tab:red", label="tip")
    title = "tip path"
    if run.ends_desired is not None:
        ax.plot(run.ends_desired[:, -1, 0], run.ends_desired[:, -1, 1], "k--", label="desired")
        title += f", max error {1e3 * float(np.max(run.tip_error)):.3g} mm"
    ax.plot(*run.ends[0, -1], "ko", mfc="none", label="start")
    ax.set(xlabel="x [m]", ylabel="y [m]", aspect="equal", title=title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _time_axes(title: str, ylabel: str):
    """A figure with one axes of a signal over time."""
    fig = Figure(figsize=(6.4, 3.8), layout="constrained")
    ax = fig.subplots()
    ax.set(title=title, xlabel="t [s]", ylabel=ylabel)
    ax.grid(alpha=0.3)
    return fig, ax


def plot_motor_angles(run: RunResult, arm: ArmModel) -> Figure:
    """Motor angles theta_i over time, against the rigid reference of the desired path if any."""
    states = run.motor_states(arm)
    if states is None:
        raise ConfigError(
            f'the motor angles figure needs the motor angles, which a run saved with save = "{run.save_mode}" lacks'
        )
    fig, ax = _time_axes("motor angles", "angle [rad]")
    theta = states[0]
    reference = None if run.ends_desired is None else rigid_motor_angles(run.ends_desired)
    for i in range(theta.shape[1]):
        color = MOTOR_COLORS[i % len(MOTOR_COLORS)]
        ax.plot(run.t, theta[:, i], color=color, label=rf"$\theta_{i + 1}$")
        if reference is not None:
            ax.plot(run.t, reference[:, i], color=color, ls="--", label=rf"$\theta_{{{i + 1},d}}$ (rigid)")
    ax.legend(fontsize=8)
    return fig


def plot_deflections(run: RunResult, arm: ArmModel) -> Figure:
    """Transverse deflection of every link's end over time: the run's ``deflection`` signal, or
    ``link_deflections`` of its joints if it has none (the same quantity)."""
    fig, ax = _time_axes("link end deflection (hub frame, left positive)", "deflection [mm]")
    if run.deflection is not None:
        w = run.deflection
    else:
        w = link_deflections(arm, run.joint_states("the deflections figure of a run without the deflection signal")[0], run.ends)
    for i in range(w.shape[1]):
        ax.plot(run.t, 1e3 * w[:, i], color=LINK_COLORS[i % len(LINK_COLORS)], label=f"link {i + 1}")
    ax.legend(fontsize=8)
    return fig


def plot_torques(run: RunResult) -> Figure:
    """Commanded motor torques and, where friction acted, the friction torques tau_f (eq. 14)."""
    fig, ax = _time_axes("motor torques", "torque [N m]")
    for i in range(run.u.shape[1]):
        color = MOTOR_COLORS[i % len(MOTOR_COLORS)]
        ax.plot(run.t, run.u[:, i], color=color, label=rf"$\tau_{i + 1}$ commanded")
        if run.z is not None and np.any(run.z[:, i] != 0):
            ax.plot(run.t, run.z[:, i], color=color, ls=":", label=rf"$\tau_{{f,{i + 1}}}$ friction")
    ax.legend(fontsize=8)
    return fig


SIGNAL_UNITS = {
    "drive_torque": "N m",
    "root_moment": "N m",
    "deflection": "m",
    "tip_acceleration": "m/s^2",
    "drive_deflection": "rad",
}
SIGNAL_TITLES = {
    "drive_torque": "motor torques applied (drive torque)",
    "root_moment": "bending moment at each link's root (left positive)",
    "tip_acceleration": "tip acceleration (world frame)",
    "drive_deflection": "compliant drives' twist (hub minus rotor)",
}
# arrays of a run file that are no further signal: the joint states, the torques and link ends
# the other figures draw, and the deflection (deflections.png)
_DRAWN = {"t", "u", "ends", "ends_desired", "deflection", *JOINT_FIELDS, *IN_MEMORY, *(NPZ_KEYS.get(f, f) for f in ("u",))}


def signal_series(run: RunResult, file_arrays: Mapping[str, np.ndarray] | None = None) -> dict[str, np.ndarray]:
    """The run's further time series, name -> (K, ...) array: every array field of ``run`` and every
    array of ``file_arrays`` (a run file's, ``RunResult.load`` keeps only its fields) with one row
    per sample, except the joint states, torques and link ends of the other figures."""
    series: dict[str, np.ndarray] = {}
    candidates = {f.name: getattr(run, f.name) for f in dataclasses.fields(run)}
    candidates.update({} if file_arrays is None else file_arrays)
    for name, x in candidates.items():
        if name in _DRAWN or name in series or not isinstance(x, np.ndarray):
            continue
        if x.ndim >= 1 and x.shape[0] == run.t.shape[0] and np.issubdtype(x.dtype, np.number):
            series[name] = x
    return series


def _column_labels(name: str, x: np.ndarray, axes: list[str] | None = None) -> list[str]:
    """One label per column of a (K, ...) signal; ``axes``: an accelerometer's (``meta["sensor_axes"]``)."""
    n = int(np.prod(x.shape[1:], dtype=int))
    if axes is not None and len(axes) == n:
        return [f"{name} {axis}" for axis in axes]
    if name == "tip_acceleration" and n == 2:
        return [r"$a_x$", r"$a_y$"]
    if name in ("drive_torque", "root_moment") and x.ndim == 2:
        return [("motor " if name == "drive_torque" else "link ") + str(i + 1) for i in range(n)]
    return [name] if n == 1 else [f"{name}[{i}]" for i in range(n)]


def plot_signal(run: RunResult, name: str, x: np.ndarray) -> Figure:
    """One signal of the run over time, every column; its unit from ``SIGNAL_UNITS`` or the run's
    ``meta["units"]`` (said to be unrecorded otherwise)."""
    unit = SIGNAL_UNITS.get(name) or run.meta.get("units", {}).get(name)
    ylabel = f"{name} [{unit}]" if unit else f"{name} [unit not recorded]"
    fig, ax = _time_axes(SIGNAL_TITLES.get(name, name), ylabel)
    columns = np.asarray(x, dtype=float).reshape(len(run.t), -1)
    colors = MOTOR_COLORS if name == "drive_torque" else LINK_COLORS
    axes = run.meta.get("sensor_axes", {}).get(name) if isinstance(run.meta.get("sensor_axes"), dict) else None
    for i, label in enumerate(_column_labels(name, x, axes)):
        if np.all(np.isnan(columns[:, i])):  # a signal a link does not have (a rigid link's root moment)
            continue
        ax.plot(run.t, columns[:, i], color=colors[i % len(colors)], label=label)
    if ax.lines:
        ax.legend(fontsize=8)
    return fig


def link_sections(run: RunResult) -> list[tuple[float, float]] | None:
    """(EI in N m^2, thickness in m) of every link from the run's recorded arm parameters
    (``meta["arm"]["links"]``; NaN for a rigid link), None if the run records none (an arm from a URDF)."""
    links = run.meta.get("arm", {}).get("links") if isinstance(run.meta.get("arm"), dict) else None
    if not isinstance(links, (list, tuple)) or not links or not all(isinstance(link, dict) for link in links):
        return None
    try:
        return [
            (float("nan"), float("nan")) if link.get("rigid") else (float(link["EI"]), float(link["thickness"])) for link in links
        ]
    except (KeyError, TypeError, ValueError):
        return None


def plot_root_strain(run: RunResult, sections: list[tuple[float, float]]) -> Figure:
    """Surface strain at each link's root on its right side, eps = M c / EI with c = thickness / 2
    (M = ``root_moment``; the left side reads -eps), in microstrain."""
    fig, ax = _time_axes("surface strain at each link's root (right side; left side: the opposite)", "strain [1e-6]")
    assert run.root_moment is not None
    for i, (ei, thickness) in enumerate(sections):
        if np.isfinite(ei) and i < run.root_moment.shape[1]:
            eps = run.root_moment[:, i] * (thickness / 2.0) / ei
            ax.plot(run.t, 1e6 * eps, color=LINK_COLORS[i % len(LINK_COLORS)], label=f"link {i + 1}")
    if ax.lines:
        ax.legend(fontsize=8)
    return fig


def missing_figures(run: RunResult) -> dict[str, str]:
    """The figures of ``write_run_figures`` that ``run``'s save mode leaves out or simplifies: name -> why."""
    missing = {}
    if run.q is None:
        missing["stroboscopic.png"] = "drawn as straight link chords (no joint angles)"
    if run.q is None and run.theta is None:
        missing["motor_angles.png"] = "left out (no motor angles)"
    if run.q is None and run.deflection is None:
        missing["deflections.png"] = "left out (no joint angles, no deflection signal)"
    return missing


def write_run_figures(
    run: RunResult, out_dir: str | Path, *, shapes: int = 9, file_arrays: Mapping[str, np.ndarray] | None = None
) -> dict[str, str]:
    """Every figure of one run its file allows as PNG files in ``out_dir``; returns file name -> what it shows.

    ``file_arrays``: the run file's arrays, for the time series it holds beyond ``RunResult``'s
    fields (``signal_series``).  Everything is drawn before the first file is written.
    """
    arm = ArmModel.from_urdf(run.urdf)
    missing = missing_figures(run)
    figures = {
        "tip_path.png": (plot_tip_path(run), "tip path against the desired one"),
        "stroboscopic.png": (plot_stroboscopic(run, shapes=shapes, arm=arm), "arm shapes with time stamps"),
    }
    if "motor_angles.png" not in missing:
        figures["motor_angles.png"] = (plot_motor_angles(run, arm), "motor angles against the rigid reference")
    if "deflections.png" not in missing:
        figures["deflections.png"] = (plot_deflections(run, arm), "link end deflections")
    figures["torques.png"] = (plot_torques(run), "commanded and friction torques")
    for name, x in signal_series(run, file_arrays).items():
        figures[f"{name}.png"] = (plot_signal(run, name, x), f"the {name} signal over time")
    sections = link_sections(run)
    if run.root_moment is not None and sections is not None and len(sections) == run.root_moment.shape[1]:
        figures["root_strain.png"] = (plot_root_strain(run, sections), "surface strain at the link roots")
    for name, (fig, _) in figures.items():
        save_figure(fig, Path(out_dir) / name)
    return {name: what for name, (_, what) in figures.items()}
