"""Flight reports from MCAP recordings: tracking and efficiency metrics, plot series."""

from voliro_gcs.analysis.report import (
    FlightReport,
    HoverPoints,
    ReportError,
    ReportMetrics,
    ReportSeries,
    compute_report,
)

__all__ = [
    "FlightReport",
    "HoverPoints",
    "ReportError",
    "ReportMetrics",
    "ReportSeries",
    "compute_report",
]
