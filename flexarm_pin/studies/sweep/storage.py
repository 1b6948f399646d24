"""Storage of a study's output directory: one JSON record per finished point, and the study's description."""

from __future__ import annotations

import json
import time
from dataclasses import asdict
from pathlib import Path

from flexarm_pin.core.fileio import write_text_atomic
from flexarm_pin.core.jsonio import json_default
from flexarm_pin.core.provenance import provenance
from flexarm_pin.studies.sweep.points import FORMAT, code_fingerprint
from flexarm_pin.studies.sweep.study import Point, Study

POINTS_DIR = "points"


def read_points(out_dir: str | Path) -> dict[str, dict]:
    """Finished point records in ``DIR/points``, by key: status "ok" or "failed" (final).

    Records of status "error" (an unexpected exception, a lost worker) and unreadable
    files are left out, so that their points are computed again.
    """
    records = {}
    for f in sorted((Path(out_dir) / POINTS_DIR).glob("*.json")):
        try:
            rec = json.loads(f.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        if isinstance(rec, dict) and rec.get("key") == f.stem and rec.get("status") in ("ok", "failed"):
            records[f.stem] = rec
    return records


def write_point(out_dir: Path, point: Point, record: dict) -> None:
    rec = {
        **record,
        "format": FORMAT,
        "run": point.spec.run if point.spec is not None else None,
        "values": point.values,
        "inputs": point.spec.inputs if point.spec is not None else None,
        "code_fingerprint": code_fingerprint(),  # part of the key (with format and inputs)
        "finished": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "provenance": provenance(integrator=record.get("integrator")),
    }
    write_text_atomic(out_dir / POINTS_DIR / f"{point.key}.json", json.dumps(rec, indent=1, default=json_default) + "\n")


def study_json(study: Study, points: list[Point]) -> dict:
    return {
        "format": FORMAT,
        "code_fingerprint": code_fingerprint(),
        "name": study.name,
        "run": study.run,
        "sample": study.sample,
        "samples": study.samples,
        "seed": study.seed,
        "parameters": [asdict(p) for p in study.parameters],
        "metrics": list(study.metrics),
        "check": study.check,
        "base": study.base,
        "points": [{"index": p.index, "key": p.key, "values": p.values, "error": p.error} for p in points],
    }
