"""Flight reports from MCAP recordings: tracking and efficiency metrics, plot series.

report.py assembles the report (``compute_report``) from streams.py (reading the recording),
timeline.py (hold and vehicle-time pairing) and metrics.py (the figures); models.py holds the
pydantic models.
"""

from voliro_gcs.analysis.models import (
    FlightReport,
    HoverPoints,
    LinkGap,
    ReportError,
    ReportMetrics,
    ReportSeries,
)
from voliro_gcs.analysis.report import compute_report

__all__ = [
    "FlightReport",
    "HoverPoints",
    "LinkGap",
    "ReportError",
    "ReportMetrics",
    "ReportSeries",
    "compute_report",
]
