"""Deprecated: flexarm_pin.sweep moved to flexarm_pin.studies.sweep; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.sweep moved to flexarm_pin.studies.sweep; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.sweep import (  # noqa: E402
    FORMAT,
    POINTS_DIR,
    Parameter,
    Point,
    PointSpec,
    Study,
    StudyReport,
    apply_values,
    arm_model,
    code_fingerprint,
    default_workers,
    estimate_worker_bytes,
    flatten,
    load_study,
    paper_base,
    read_points,
    resolve,
    run_point,
    run_study,
    study_from_dict,
    table_rows,
    write_results,
)

__all__ = [
    "FORMAT",
    "POINTS_DIR",
    "Parameter",
    "Point",
    "PointSpec",
    "Study",
    "StudyReport",
    "apply_values",
    "arm_model",
    "code_fingerprint",
    "default_workers",
    "estimate_worker_bytes",
    "flatten",
    "load_study",
    "paper_base",
    "read_points",
    "resolve",
    "run_point",
    "run_study",
    "study_from_dict",
    "table_rows",
    "write_results",
]
