"""Vehicle parameters over the MAVLink parameter protocol.

The link's errors answer through the handlers of ``api.errors``: an unknown parameter 404, a
refused value 422, no answer 504, no vehicle 409.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path
from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt

from voliro_gcs.api.deps import Authorized, ConnectedLinkDep, ServicesDep, connected_link
from voliro_gcs.link import ParamValue

router = APIRouter(prefix="/params", tags=["params"])
PARAM_NAME_RE = re.compile(r"^[A-Za-z0-9_]{1,16}$")
ParamName = Annotated[str, Path(description="PX4-style name, 1..16 of A-Z a-z 0-9 _")]


class Param(BaseModel):
    name: str
    value: float | int
    type: Literal["float", "int32"]


class ParamUpdate(BaseModel):
    model_config = ConfigDict(extra="forbid")
    value: StrictInt | StrictFloat


def _param(p: ParamValue) -> Param:
    kind: Literal["float", "int32"] = "int32" if p.type == "int32" else "float"
    return Param(name=p.name, value=p.value, type=kind)


def _check_name(name: str) -> None:
    if not PARAM_NAME_RE.match(name):
        raise HTTPException(
            status_code=422,
            detail=f"parameter name {name!r} must be 1..16 characters of A-Z, a-z, 0-9 and _",
        )


@router.get("")
async def list_params(link: ConnectedLinkDep) -> list[Param]:
    return [_param(p) for p in await link.params.get_all()]


@router.get("/{name}", responses={404: {"description": "unknown parameter"}})
async def get_param(services: ServicesDep, name: ParamName) -> Param:
    _check_name(name)
    link = connected_link(services)  # after the name's check: 422 whatever the link's state
    return _param(await link.params.get(name))


@router.put(
    "/{name}",
    dependencies=[Authorized],
    responses={404: {"description": "unknown parameter"}, 422: {"description": "refused"}},
)
async def set_param(services: ServicesDep, name: ParamName, body: ParamUpdate) -> Param:
    _check_name(name)
    if isinstance(body.value, float) and not math.isfinite(body.value):
        raise HTTPException(status_code=422, detail="value must be a finite number")
    link = connected_link(services)  # after the body's checks: 422 whatever the link's state
    current = await link.params.get(name)
    if current.type == "int32" and isinstance(body.value, float) and not body.value.is_integer():
        raise HTTPException(
            status_code=422,
            detail=f"{name} is an int32 parameter; {body.value!r} is not an integer",
        )
    return _param(await link.params.set(name, body.value))
