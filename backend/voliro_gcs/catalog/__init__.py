"""SQLAlchemy flight catalog (SQLite by default, any SQLAlchemy URL)."""

from voliro_gcs.catalog.campaign_files import CampaignFileError, read_campaign
from voliro_gcs.catalog.campaigns import (
    CampaignCatalog,
    CampaignDetail,
    CampaignNotFoundError,
    CampaignSummary,
)
from voliro_gcs.catalog.catalog import (
    FlightCatalog,
    FlightNotFoundError,
    FlightStatus,
    FlightSummary,
)

__all__ = [
    "CampaignCatalog",
    "CampaignDetail",
    "CampaignFileError",
    "CampaignNotFoundError",
    "CampaignSummary",
    "FlightCatalog",
    "FlightNotFoundError",
    "FlightStatus",
    "FlightSummary",
    "read_campaign",
]
