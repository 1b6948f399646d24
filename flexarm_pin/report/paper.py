"""Deprecated: flexarm_pin.report.paper moved to flexarm_pin.studies.paper_report; the old path goes in the next release."""

import warnings

warnings.warn(
    "flexarm_pin.report.paper moved to flexarm_pin.studies.paper_report; the old path goes in the next release",
    DeprecationWarning,
    stacklevel=2,
)

from flexarm_pin.studies.paper_report import (  # noqa: E402
    STROBE,
    report_markdown,
    write_case_report,
)

__all__ = [
    "STROBE",
    "report_markdown",
    "write_case_report",
]
