"""Vehicle parameters over the MAVLink parameter protocol."""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path
from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt

from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.link import LinkError, LinkTimeoutError, ParamError, ParamValue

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


def _require_vehicle(services: ServicesDep) -> None:
    if services.link.link_state != "connected":
        raise HTTPException(
            status_code=409, detail=f"no vehicle: the link is {services.link.link_state}"
        )


@router.get("")
async def list_params(services: ServicesDep) -> list[Param]:
    _require_vehicle(services)
    try:
        values = await services.link.param_list()
    except LinkTimeoutError as exc:
        raise HTTPException(status_code=504, detail=str(exc)) from None
    except LinkError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return [_param(p) for p in values]


@router.get("/{name}", responses={404: {"description": "unknown parameter"}})
async def get_param(services: ServicesDep, name: ParamName) -> Param:
    _check_name(name)
    _require_vehicle(services)
    try:
        p = await services.link.param_get(name)
    except ParamError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    except LinkError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return _param(p)


@router.put(
    "/{name}",
    dependencies=[Authorized],
    responses={404: {"description": "unknown parameter"}, 422: {"description": "refused"}},
)
async def set_param(services: ServicesDep, name: ParamName, body: ParamUpdate) -> Param:
    _check_name(name)
    if isinstance(body.value, float) and not math.isfinite(body.value):
        raise HTTPException(status_code=422, detail="value must be a finite number")
    _require_vehicle(services)
    try:
        current = await services.link.param_get(name)
    except ParamError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    except LinkError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    if current.type == "int32" and isinstance(body.value, float) and not body.value.is_integer():
        raise HTTPException(
            status_code=422,
            detail=f"{name} is an int32 parameter; {body.value!r} is not an integer",
        )
    try:
        p = await services.link.param_set(name, body.value)
    except LinkTimeoutError as exc:
        raise HTTPException(status_code=504, detail=str(exc)) from None
    except ParamError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    except LinkError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return _param(p)
