"""Vehicle parameters over the MAVLink parameter protocol, their PX4 metadata (the vehicle's
component metadata over MAVLink FTP, else the bundled definitions) and QGroundControl
``.params`` files (download; a loaded file's differences from the vehicle, before applying).

The link's errors answer through the handlers of ``api.errors``: an unknown parameter 404, a
refused value 422, no answer 504, no vehicle 409.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException, Path, UploadFile
from fastapi.responses import PlainTextResponse
from pydantic import BaseModel, ConfigDict, StrictFloat, StrictInt
from voliro_core.mavlink import qgc_params

from voliro_gcs.api.deps import Authorized, ConnectedLinkDep, ServicesDep, connected_link
from voliro_gcs.link import MetadataError, ParamValue
from voliro_gcs.params.metadata import (
    MetadataSchemaError,
    ParamMetadata,
    bundled,
    parse_parameter_document,
)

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


class ParamFileChange(BaseModel):
    """One parameter whose value in the file differs from the vehicle's."""

    line: int
    name: str
    type: Literal["float", "int32"]
    current: float | int
    file_value: float | int


class ParamsFileDiff(BaseModel):
    changes: list[ParamFileChange]
    unchanged: int  # parameters with the vehicle's value already
    unknown: list[str]  # names the vehicle does not have (not applied)
    other_vehicle: int | None  # the file's Vehicle-Id when it is not this vehicle's


@router.get("/metadata")
async def param_metadata(services: ServicesDep) -> ParamMetadata:
    """The vehicle's parameter metadata (COMPONENT_METADATA, MAVLink FTP), else the bundled."""
    link = services.link
    if link.link_state != "connected":
        return bundled(f"no vehicle: the link is {link.link_state}")
    try:
        got = await link.metadata.parameter_metadata()
        params = parse_parameter_document(got.document, got.uri)
    except (MetadataError, MetadataSchemaError) as exc:
        return bundled(str(exc))
    return ParamMetadata(source="vehicle", uri=got.uri, crc=got.crc, parameters=params)


@router.get("/file", response_class=PlainTextResponse)
async def download_params_file(link: ConnectedLinkDep) -> PlainTextResponse:
    """All parameters as a QGroundControl .params file."""
    values = await link.params.get_all()
    sysid, compid = link.target()
    text = qgc_params.serialise(
        ((p.name, p.value, _mav_type(p)) for p in values), system_id=sysid, component_id=compid
    )
    return PlainTextResponse(
        text, headers={"Content-Disposition": f'attachment; filename="vehicle{sysid}.params"'}
    )


@router.post("/file/diff", responses={422: {"description": "a malformed line (named)"}})
async def diff_params_file(file: UploadFile, services: ServicesDep) -> ParamsFileDiff:
    """What applying the uploaded .params file would change: name, the vehicle's value, the
    file's. Nothing is set (the client applies the changes it keeps, one PUT each)."""
    limit = services.settings.max_upload_bytes
    data = await file.read(limit + 1)
    if len(data) > limit:
        raise HTTPException(status_code=413, detail=f"file is larger than {limit} bytes")
    try:
        rows = qgc_params.parse(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise HTTPException(status_code=422, detail=f"not a text file: {exc}") from None
    except qgc_params.ParamsFileError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    link = connected_link(services)  # after the file's check: 422 whatever the link's state
    current = {p.name: p for p in await link.params.get_all()}
    sysid = link.target()[0]
    changes, unknown, unchanged = [], [], 0
    for row in rows:
        cur = current.get(row.name)
        if cur is None:
            unknown.append(row.name)
        elif _differs(cur, row.value):
            kind = _param(cur).type
            value = int(row.value) if kind == "int32" else float(row.value)
            changes.append(ParamFileChange(line=row.line, name=row.name, type=kind,
                                           current=cur.value, file_value=value))  # fmt: skip
        else:
            unchanged += 1
    others = {r.system_id for r in rows if r.system_id != sysid}
    return ParamsFileDiff(changes=changes, unchanged=unchanged, unknown=unknown,
                          other_vehicle=min(others) if others else None)  # fmt: skip


def _mav_type(p: ParamValue) -> int:
    int32 = p.type == "int32"
    return qgc_params.MAV_PARAM_TYPE_INT32 if int32 else qgc_params.MAV_PARAM_TYPE_REAL32


def _differs(cur: ParamValue, value: float | int) -> bool:
    if cur.type == "int32":
        return int(cur.value) != value
    # Both at float32: the vehicle holds float32, the file may carry more digits.
    return qgc_params.format_value(cur.value, 9) != qgc_params.format_value(value, 9)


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
