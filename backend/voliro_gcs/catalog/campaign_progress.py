"""A running campaign's progress: re-read its results directory when it gained flights.

`voliro-sim campaign` writes one Parquet part per finished flight (atomically, by rename), so
the number of part files is the number of finished flights. A campaign registered while it
still runs is re-read when that number differs from the catalog's; the re-read keeps its
first registration time. Counting the parts is a directory listing, cheap enough for every
GET of an unfinished campaign (the page polls).
"""

from __future__ import annotations

import logging
from pathlib import Path

from voliro_gcs.catalog.campaign_files import MANIFEST, PARTS, CampaignFileError, read_campaign
from voliro_gcs.catalog.campaigns import CampaignCatalog, CampaignSummary

log = logging.getLogger(__name__)


def part_count(folder: Path) -> int | None:
    """Finished flights in ``folder`` (None when it is gone or unreadable)."""
    try:
        return sum(1 for _ in (folder / PARTS).glob("flight-*.parquet"))
    except OSError:
        return None


def refresh(catalog: CampaignCatalog, campaign_id: str) -> CampaignSummary:
    """Re-read the campaign's directory now. CampaignNotFoundError, or CampaignFileError when
    the directory is gone or now holds another campaign (the stored rows stay)."""
    current = catalog.get_summary(campaign_id)
    data = read_campaign(Path(current.path))
    if data.spec_hash != campaign_id:
        raise CampaignFileError(f"{current.path} now holds another campaign (spec hash "
                                f"{data.spec_hash[:12]}, registered {campaign_id[:12]}): "
                                f"register it as a campaign of its own")
    return catalog.register(data, registered_at=current.registered_at)


def refresh_if_changed(catalog: CampaignCatalog, summary: CampaignSummary) -> CampaignSummary:
    """``summary`` re-read when the campaign is unfinished and its directory has another
    number of finished flights; as it is when finished, unchanged or unreadable (logged)."""
    if summary.flights_done >= summary.flights_planned:
        return summary
    folder = Path(summary.path)
    count = part_count(folder)
    if count is None or count == summary.flights_done or not (folder / MANIFEST).is_file():
        return summary
    try:
        return refresh(catalog, summary.id)
    except CampaignFileError as exc:  # a part being replaced, a moved directory: next poll
        log.warning("campaign %s: not refreshed: %s", summary.id[:12], exc)
        return summary
