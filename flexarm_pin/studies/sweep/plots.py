"""Figures of a study: figures of merit against each swept parameter, and a heat map over the first two."""

from __future__ import annotations

import io
import re
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from flexarm_pin.core.fileio import write_bytes_atomic
from flexarm_pin.studies.case_result import RUN_LABELS, SWEPT_RUNS, error_key
from flexarm_pin.studies.sweep.common import fmt_value

if TYPE_CHECKING:
    from flexarm_pin.studies.sweep.study import Study


def _metric_groups(run: str, rows: list[dict]) -> tuple[list[str], list[str]]:
    """(error metrics, peak-torque metrics) present in the rows."""
    names: dict[str, None] = {}
    for r in rows:
        for k in r:
            names.setdefault(k)
    errors: list[str]
    if run == "paper":
        errors = [m for m in map(error_key, SWEPT_RUNS) if m in names]
        torques = [m for m in names if re.match(r"peak_tau_(preshaped_pd|pd)_\d+$", m)]
    else:
        errors = [m for m in ("max_rel_tip_error",) if m in names]
        torques = [m for m in names if re.match(r"peak_tau_\d+$", m)]
    return errors, torques


_LABELS = {"max_rel_tip_error": "max relative tip error", **{error_key(run): RUN_LABELS[run] for run in SWEPT_RUNS}}


def _label(metric: str) -> str:
    if metric in _LABELS:
        return _LABELS[metric]
    m = re.match(r"peak_tau_(?:(preshaped_pd|pd|open_loop)_)?(\d+)$", metric)
    if m:
        run = {"preshaped_pd": "pre-shaped + PD, ", "pd": "plain PD, ", "open_loop": "open loop, ", None: ""}[m.group(1)]
        return f"{run}motor {m.group(2)}"
    return metric


def _line_style(metric: str) -> str:
    return ":" if "open_loop" in metric else "--" if re.search(r"(^|_)pd(_\d+)?$", metric) and "preshaped" not in metric else "-"


def _marker(metric: str) -> str:
    m = re.search(r"_(\d+)$", metric)
    return "os^vD"[(int(m.group(1)) - 1) % 5] if m else "o"


def _axis_values(values: list) -> tuple[np.ndarray, list[str] | None]:
    """Positions for plotting and tick labels for categorical values (strings, booleans)."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return np.asarray(values, dtype=float), None
    cats = [fmt_value(v) for v in _levels(values)]
    return np.array([cats.index(fmt_value(v)) for v in values], dtype=float), cats


def plot_study(study: Study, rows: list[dict], plot_dir: Path) -> tuple[Path, ...]:
    """Figures of merit against each swept parameter, and a heat map over the first two (grid).

    Returns the PNG files written (none if no point finished).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if r["status"] == "ok"]
    errors, torques = _metric_groups(study.run, ok)
    if not ok or not (errors or torques):
        return ()
    written = []
    keys = [p.key for p in study.parameters]
    for key in keys:
        others = [k for k in keys if k != key]
        groups: dict[tuple, list[dict]] = {}
        for r in ok:
            groups.setdefault(tuple(r[k] for k in others), []).append(r)
        line = study.sample == "grid" and len(groups) <= 6
        panels = [(m, "max relative tip error (%)", 100.0) for m in [errors] if m]
        panels += [(m, "peak motor torque (N m)", 1.0) for m in [torques] if m]
        fig, axes = plt.subplots(1, len(panels), figsize=(6.0 * len(panels), 4.2), squeeze=False)
        for ax, (metrics, ylabel, scale) in zip(axes[0], panels, strict=True):
            for gi, (g, members) in enumerate(groups.items()):
                members = sorted(members, key=lambda r: _sort_key(r[key]))
                x, cats = _axis_values([r[key] for r in members])
                suffix = ", ".join(f"{k} = {fmt_value(v)}" for k, v in zip(others, g, strict=True))
                for m in metrics:
                    y = np.array([np.nan if r.get(m) is None else r[m] * scale for r in members])
                    label = _label(m) + (f" ({suffix})" if suffix and line else "")
                    # colour: the other parameters' values; line style: the run; marker: the motor
                    style = {"color": f"C{gi % 10}" if len(groups) > 1 else None, "label": label}
                    if line:
                        ax.plot(x, y, linestyle=_line_style(m), marker=_marker(m), **style)
                    else:
                        ax.scatter(x, y, s=12, marker=_marker(m), **{**style, "label": _label(m) if gi == 0 else None})
                if cats is not None:
                    ax.set_xticks(range(len(cats)), cats)
            values = [r[m] * scale for r in ok for m in metrics if isinstance(r.get(m), (int, float)) and r[m] > 0]
            if values and max(values) > 30 * min(values):
                ax.set_yscale("log")  # an outlier (a failed optimization) would flatten the rest
            xs = [r[key] for r in ok]
            if all(isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0 for v in xs) and max(xs) >= 10 * min(xs):
                ax.set_xscale("log")  # e.g. rods per link, 10 to 200
                levels = _levels(xs)
                if len(levels) <= 12:
                    ax.set_xticks(levels, [fmt_value(v) for v in levels])
                    ax.minorticks_off()
            ax.set_xlabel(key)
            ax.set_ylabel(ylabel)
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=7)
        fig.suptitle(f"{study.name}: against {key}")
        fig.tight_layout()
        written.append(_save(fig, plot_dir / f"{_file_name(key)}.png"))
        plt.close(fig)
    if len(keys) >= 2:
        written.append(_heat_map(study, ok, keys[0], keys[1], errors[:2] or torques[:1], plot_dir, plt))
    return tuple(written)


def _heat_map(study: Study, rows: list[dict], kx: str, ky: str, metrics: list[str], plot_dir: Path, plt) -> Path:
    fig, axes = plt.subplots(1, len(metrics), figsize=(5.5 * len(metrics), 4.2), squeeze=False)
    for ax, m in zip(axes[0], metrics, strict=True):
        scale = 100.0 if "error" in m else 1.0
        if study.sample == "grid":
            xs, ys = _levels([r[kx] for r in rows]), _levels([r[ky] for r in rows])
            z = np.full((len(ys), len(xs)), np.nan)
            counts = np.zeros_like(z)
            for r in rows:
                if r.get(m) is not None:
                    i, j = ys.index(r[ky]), xs.index(r[kx])
                    z[i, j] = (0.0 if counts[i, j] == 0 else z[i, j]) + scale * r[m]
                    counts[i, j] += 1
            z = np.where(counts > 0, z / np.maximum(counts, 1), np.nan)  # averaged over the other parameters
            im = ax.imshow(z, origin="lower", aspect="auto", cmap="viridis")
            ax.set_xticks(range(len(xs)), [fmt_value(v) for v in xs], rotation=45)
            ax.set_yticks(range(len(ys)), [fmt_value(v) for v in ys])
            for i in range(len(ys)):
                for j in range(len(xs)):
                    if np.isfinite(z[i, j]):
                        light = np.nanmax(z) > np.nanmin(z) and z[i, j] > 0.5 * (np.nanmax(z) + np.nanmin(z))
                        ax.text(j, i, f"{z[i, j]:.3g}", ha="center", va="center", fontsize=7, color="k" if light else "w")
        else:
            x, xc = _axis_values([r[kx] for r in rows])
            y, yc = _axis_values([r[ky] for r in rows])
            im = ax.scatter(x, y, c=[scale * r[m] for r in rows], cmap="viridis", s=20)
            if xc:
                ax.set_xticks(range(len(xc)), xc)
            if yc:
                ax.set_yticks(range(len(yc)), yc)
        fig.colorbar(im, ax=ax, label="max relative tip error (%)" if "error" in m else "peak motor torque (N m)")
        ax.set_xlabel(kx)
        ax.set_ylabel(ky)
        ax.set_title(_label(m))
    fig.suptitle(f"{study.name}: {ky} against {kx}")
    fig.tight_layout()
    path = _save(fig, plot_dir / f"heatmap_{_file_name(kx)}__{_file_name(ky)}.png")
    plt.close(fig)
    return path


def _sort_key(v: Any) -> tuple:
    return (0, v, "") if isinstance(v, (int, float)) and not isinstance(v, bool) else (1, 0, str(v))


def _levels(values: list) -> list:
    """The distinct values, sorted (numbers first, then the rest by name)."""
    return sorted(dict.fromkeys(values), key=_sort_key)


def _save(fig, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    write_bytes_atomic(path, buf.getvalue())
    return path


def _file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key).strip("_")
