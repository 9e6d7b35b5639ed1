"""The vehicle's text messages (STATUSTEXT, reassembled): GET /api/messages."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query

from voliro_gcs.api.deps import ServicesDep
from voliro_gcs.state.messages import VehicleMessage

router = APIRouter(tags=["state"])


@router.get("/messages", response_model=list[VehicleMessage])
async def get_messages(
    services: ServicesDep,
    since: Annotated[
        int, Query(ge=0, description="only messages with a larger seq (0: all kept)")
    ] = 0,
    limit: Annotated[int | None, Query(ge=1, le=1000, description="the latest this many")] = None,
) -> list[VehicleMessage]:
    """The vehicle's messages kept by the ground station (the last 500), oldest first."""
    return services.link.state.messages.since(since, limit)
