"""Simulation campaigns in the catalog: register a results directory, list, get one.

``POST /campaigns`` reads a directory on the ground station's own file system (where
`voliro-sim campaign --out DIR` wrote it, or a copy): the manifest and the Parquet rows
(catalog.campaign_files), refusing a directory that is not a campaign's with a 422 naming
the file and the problem. Registering again replaces the campaign (same spec hash).

A campaign registered while it runs advances: the GETs re-read an unfinished campaign's
directory when its number of finished flights changed (catalog.campaign_progress), and
``POST /campaigns/{id}/refresh`` re-reads it now. ``GET /campaigns/{id}/analysis`` gives the
Campaigns page's histograms, sensitivity matrix and Pareto front (catalog.campaign_analysis);
``POST /campaigns/{id}/flights/{index}/fly`` puts the connected simulator into that flight's
configuration (api.campaign_fly).
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

from voliro_gcs.api.campaign_fly import CampaignFlyResult, fly_flight
from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.api.services import Services
from voliro_gcs.catalog import (
    CampaignDetail,
    CampaignFileError,
    CampaignNotFoundError,
    CampaignSummary,
    read_campaign,
)
from voliro_gcs.catalog.campaign_analysis import CampaignAnalysis, analyse
from voliro_gcs.catalog.campaign_progress import refresh, refresh_if_changed

router = APIRouter(prefix="/campaigns", tags=["campaigns"])


class CampaignRegister(BaseModel):
    path: str = Field(min_length=1, description="the campaign's results directory "
                      "(`voliro-sim campaign --out DIR`) on the ground station's machine")


NOT_FOUND: dict[int | str, dict[str, Any]] = {404: {"description": "no such campaign"}}


@router.get("")
def list_campaigns(services: ServicesDep) -> list[CampaignSummary]:
    """All campaigns, the latest registered first; unfinished ones re-read when they gained
    flights."""
    catalog = services.catalog.campaigns
    return [refresh_if_changed(catalog, c) for c in catalog.list()]


def _detail(services: Services, campaign_id: str) -> CampaignDetail:
    catalog = services.catalog.campaigns
    try:
        refresh_if_changed(catalog, catalog.get_summary(campaign_id))
        detail: CampaignDetail = catalog.get(campaign_id)
    except CampaignNotFoundError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from exc
    return detail


@router.get("/{campaign_id}", responses=NOT_FOUND)
def get_campaign(services: ServicesDep, campaign_id: str) -> CampaignDetail:
    return _detail(services, campaign_id)


@router.get("/{campaign_id}/analysis", responses=NOT_FOUND)
def get_campaign_analysis(services: ServicesDep, campaign_id: str) -> CampaignAnalysis:
    """Per-metric histograms, the inputs x metrics Spearman matrix, the Pareto front."""
    return analyse(_detail(services, campaign_id))


@router.post(
    "/{campaign_id}/refresh",
    dependencies=[Authorized],
    responses={**NOT_FOUND, 422: {"description": "the directory is gone or changed campaign"}},
)
async def refresh_campaign(services: ServicesDep, campaign_id: str) -> CampaignSummary:
    """Re-read the campaign's results directory now."""
    try:
        summary: CampaignSummary = await asyncio.to_thread(
            refresh, services.catalog.campaigns, campaign_id)
    except CampaignNotFoundError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from exc
    except CampaignFileError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from exc
    return summary


@router.post(
    "/{campaign_id}/flights/{index}/fly",
    dependencies=[Authorized],
    responses={404: {"description": "no such campaign or finished flight"},
               409: {"description": "no vehicle, armed, or not a VoliroX simulator"},
               422: {"description": "the trajectory file is missing/invalid, or a value "
                                    "was refused"},
               504: {"description": "the vehicle did not confirm a parameter"}},
)
async def fly_campaign_flight(services: ServicesDep, campaign_id: str,
                              index: int) -> CampaignFlyResult:
    """Put the connected simulator into flight ``index``'s configuration (its SIM_ world
    parameters, its flight-software parameters, its seed) and store its trajectory."""
    return await fly_flight(services, campaign_id, index)


@router.post(
    "",
    status_code=201,
    dependencies=[Authorized],
    responses={422: {"description": "not a campaign results directory (the reason)"}},
)
async def register_campaign(services: ServicesDep, body: CampaignRegister) -> CampaignSummary:
    try:
        data = await asyncio.to_thread(read_campaign, Path(body.path).expanduser())
    except CampaignFileError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from exc
    summary: CampaignSummary = await asyncio.to_thread(services.catalog.campaigns.register,
                                                       data)
    return summary
