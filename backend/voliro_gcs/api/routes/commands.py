"""Vehicle commands: arm, disarm, takeoff, land, hold (MAV_CMDs through the link)."""

from __future__ import annotations

import math
from typing import Annotated, Literal

from fastapi import APIRouter, Body, HTTPException
from pydantic import BaseModel, ConfigDict, Field, field_validator

from voliro_gcs.api.deps import Authorized, ServicesDep, connected_link

router = APIRouter(prefix="/commands", tags=["commands"])
TAKEOFF_MAX_ALTITUDE_M = 100.0  # a sanity bound on the request, the vehicle checks its own


class CommandBody(BaseModel):
    model_config = ConfigDict(extra="forbid")
    altitude_m: float | None = Field(
        None,
        gt=0.0,
        le=TAKEOFF_MAX_ALTITUDE_M,
        description="takeoff only: metres above the take-off point",
    )

    @field_validator("altitude_m")
    @classmethod
    def _finite(cls, value: float | None) -> float | None:
        if value is not None and not math.isfinite(value):
            raise ValueError("altitude_m must be a finite number")
        return value


class CommandResponse(BaseModel):
    accepted: bool
    result: str
    message: str


CommandName = Literal["arm", "disarm", "takeoff", "land", "hold"]


@router.post(
    "/{name}",
    dependencies=[Authorized],
    responses={409: {"description": "refused by the vehicle, or no vehicle"}},
)
async def command(
    services: ServicesDep,
    name: CommandName,
    body: Annotated[CommandBody | None, Body()] = None,
) -> CommandResponse:
    altitude_m = body.altitude_m if body is not None else None
    if altitude_m is not None and name != "takeoff":
        raise HTTPException(status_code=422, detail=f"altitude_m applies to takeoff, not {name}")
    connected_link(services)  # after the body's checks: a bad request gets 422 without a vehicle
    outcome = await services.command(name, altitude_m)  # link errors: api.errors handlers
    if not outcome.accepted:
        raise HTTPException(status_code=409, detail=outcome.message)
    return CommandResponse(accepted=True, result=outcome.result, message=outcome.message)
