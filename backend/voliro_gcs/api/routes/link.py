"""The components on the MAVLink link: GET /api/link/components.

Read-only monitoring like GET /api/state (docs/api.md): every sender the link heard recently
(system id, component id, source address, HEARTBEAT type and autopilot, message count), which
one is the pinned vehicle, and the signing refusals. The signing key itself never appears.
"""

from __future__ import annotations

import time
from typing import Any

from fastapi import APIRouter
from pydantic import BaseModel, Field

from voliro_gcs.api.deps import ServicesDep
from voliro_gcs.link import Component
from voliro_gcs.link.dialect import DIALECT
from voliro_gcs.state.decode import MAV_AUTOPILOT_NAMES

router = APIRouter(prefix="/link", tags=["link"])
_mod: Any = DIALECT


class LinkComponent(BaseModel):
    system_id: int
    component_id: int
    address: str = Field(description='source address, "host:port" (a device path on serial)')
    mav_type: str | None = Field(
        default=None, description='HEARTBEAT type ("DODECAROTOR", "ONBOARD_CONTROLLER", ...)'
    )
    autopilot: str | None = Field(default=None, description='"PX4", "INVALID", ...')
    last_seen_s: float = Field(description="seconds since its last message")
    messages: int = Field(description="messages received from it")
    pinned: bool = Field(description="this is the vehicle the ground station listens to")


class LinkComponents(BaseModel):
    url: str
    vehicle_system_id: int | None = Field(
        default=None, description="the configured vehicle system id; None = first autopilot"
    )
    signing: bool = Field(description="MAVLink 2 signing required")
    refused_unsigned: int = Field(description="frames refused for having no signature")
    refused_bad_signature: int = Field(description="frames refused for a wrong signature")
    forgotten: int = Field(description="components dropped from the bounded list")
    components: list[LinkComponent]


def _type_name(mav_type: int | None) -> str | None:
    if mav_type is None:
        return None
    entry = _mod.enums["MAV_TYPE"].get(mav_type)
    return entry.name.removeprefix("MAV_TYPE_") if entry is not None else str(mav_type)


def _autopilot_name(autopilot: int | None) -> str | None:
    if autopilot is None:
        return None
    if autopilot in MAV_AUTOPILOT_NAMES:
        return MAV_AUTOPILOT_NAMES[autopilot]
    entry = _mod.enums["MAV_AUTOPILOT"].get(autopilot)
    return entry.name.removeprefix("MAV_AUTOPILOT_") if entry is not None else str(autopilot)


def _public(c: Component, pinned: bool, now_s: float) -> LinkComponent:
    host, port = c.address
    return LinkComponent(
        system_id=c.system_id,
        component_id=c.component_id,
        address=f"{host}:{port}" if port else host,
        mav_type=_type_name(c.mav_type),
        autopilot=_autopilot_name(c.autopilot),
        last_seen_s=max(0.0, now_s - c.last_seen_s),
        messages=c.messages,
        pinned=pinned,
    )


@router.get("/components")
def link_components(services: ServicesDep) -> LinkComponents:
    link = services.link
    now_s = time.monotonic()
    counters = link.signing_counters
    return LinkComponents(
        url=link.url,
        vehicle_system_id=link.vehicle_system_id,
        signing=counters is not None,
        refused_unsigned=counters.unsigned if counters is not None else 0,
        refused_bad_signature=counters.bad_signature if counters is not None else 0,
        forgotten=link.components.forgotten,
        components=[_public(c, pinned, now_s) for c, pinned in link.component_list()],
    )
