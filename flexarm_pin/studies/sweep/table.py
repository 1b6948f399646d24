"""The results table of a study: one row per point (swept values, figures of merit, inputs) -> CSV, Parquet."""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

from flexarm_pin.core.fileio import write_bytes_atomic, write_text_atomic
from flexarm_pin.studies.sweep.study import Point, Study


def table_rows(study: Study, points: list[Point], records: dict[str, dict]) -> tuple[list[str], list[dict]]:
    """One row per point: index, key, status, swept values, figures of merit, error, every input."""
    rows = []
    metric_names: dict[str, None] = {}
    input_names: dict[str, None] = {}
    for p in points:
        rec = records.get(p.key)
        row: dict[str, Any] = {"point": p.index, "key": p.key, "status": "pending" if rec is None else rec["status"]}
        row.update(p.values)
        metrics = {} if rec is None else rec.get("metrics", {})
        for k in metrics:
            metric_names.setdefault(k)
        row.update(metrics)
        row["wall_time_s"] = None if rec is None else rec.get("wall_time_s")
        row["cpu_time_s"] = None if rec is None else rec.get("cpu_time_s")
        row["error"] = None if rec is None else rec.get("error")
        if p.spec is not None:
            flat = flatten(p.spec.inputs)
            for k in flat:
                input_names.setdefault(k)
            row.update({k: v for k, v in flat.items() if k not in p.values})
        rows.append(row)
    swept = [p.key for p in study.parameters]
    columns = ["point", "key", "status", *swept, *metric_names, "wall_time_s", "cpu_time_s", "error"]
    columns += [k for k in input_names if k not in columns]
    return columns, rows


def flatten(d: dict, prefix: str = "") -> dict:
    """Nested inputs -> {"arm.links[1].segments": 99, "control.kp[1]": 25.0, ...} (lists 1-based)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        elif isinstance(v, (list, tuple)):
            for i, x in enumerate(v, start=1):
                if isinstance(x, dict):
                    out.update(flatten(x, f"{name}[{i}]."))
                else:
                    out[f"{name}[{i}]"] = x
        else:
            out[name] = v
    return out


def write_results(study: Study, points: list[Point], records: dict[str, dict], out_dir: Path) -> tuple[Path, tuple[Path, ...]]:
    """``results.csv`` (and ``results.parquet`` if pyarrow imports) and the plots; returns (csv, plots)."""
    columns, rows = table_rows(study, points, records)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for row in rows:
        w.writerow({k: "" if row.get(k) is None else row[k] for k in columns})
    table = out_dir / "results.csv"
    write_text_atomic(table, buf.getvalue())
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pass
    else:
        arrays = {}
        for c in columns:
            col = [row.get(c) for row in rows]
            kinds = {type(x) for x in col if x is not None}
            if kinds == {int, float}:
                col = [None if x is None else float(x) for x in col]
            elif len(kinds) > 1:
                col = [None if x is None else str(x) for x in col]
            arrays[c] = col
        sink = pa.BufferOutputStream()
        pq.write_table(pa.table(arrays), sink)
        write_bytes_atomic(out_dir / "results.parquet", sink.getvalue().to_pybytes())
    from flexarm_pin.studies.sweep.plots import plot_study  # matplotlib only when the table is written

    plots = plot_study(study, rows, out_dir / "plots")
    return table, plots
