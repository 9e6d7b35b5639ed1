"""Simulation campaigns in the catalog: register a results directory, list, get one.

``POST /campaigns`` reads a directory on the ground station's own file system (where
`voliro-sim campaign --out DIR` wrote it, or a copy): the manifest and the Parquet rows
(catalog.campaign_files), refusing a directory that is not a campaign's with a 422 naming
the file and the problem. Registering again replaces the campaign (same spec hash).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel, Field

from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.catalog import (
    CampaignDetail,
    CampaignFileError,
    CampaignNotFoundError,
    CampaignSummary,
    read_campaign,
)

router = APIRouter(prefix="/campaigns", tags=["campaigns"])


class CampaignRegister(BaseModel):
    path: str = Field(min_length=1, description="the campaign's results directory "
                      "(`voliro-sim campaign --out DIR`) on the ground station's machine")


@router.get("")
def list_campaigns(services: ServicesDep) -> list[CampaignSummary]:
    campaigns: list[CampaignSummary] = services.catalog.campaigns.list()
    return campaigns


@router.get("/{campaign_id}", responses={404: {"description": "no such campaign"}})
def get_campaign(services: ServicesDep, campaign_id: str) -> CampaignDetail:
    try:
        detail: CampaignDetail = services.catalog.campaigns.get(campaign_id)
    except CampaignNotFoundError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from exc
    return detail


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
