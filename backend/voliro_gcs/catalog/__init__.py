"""SQLAlchemy flight catalog (SQLite by default, any SQLAlchemy URL)."""

from voliro_gcs.catalog.catalog import (
    FlightCatalog,
    FlightNotFoundError,
    FlightStatus,
    FlightSummary,
)

__all__ = ["FlightCatalog", "FlightNotFoundError", "FlightStatus", "FlightSummary"]
