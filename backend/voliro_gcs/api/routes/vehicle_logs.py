"""Onboard logs of the vehicle (MAVLink log protocol): list, download jobs with progress, file.

The link's errors answer through the handlers of ``api.errors``: no such log 404, no answer
504, no vehicle 409.
"""

from __future__ import annotations

import asyncio
import logging
from datetime import UTC, datetime
from pathlib import Path
from typing import Annotated, Literal

from fastapi import APIRouter, HTTPException
from fastapi import Path as PathParam
from fastapi.responses import FileResponse
from pydantic import BaseModel

from voliro_gcs.api.deps import Authorized, ConnectedLinkDep, ServicesDep, connected_link
from voliro_gcs.api.services import Services
from voliro_gcs.link import LogEntry

log = logging.getLogger(__name__)
router = APIRouter(prefix="/vehicle/logs", tags=["vehicle logs"])
LogId = Annotated[int, PathParam(ge=0, le=65535, description="the vehicle's log id")]


class OnboardLog(BaseModel):
    id: int
    time_utc: str | None
    size_bytes: int


class LogDownloadStatus(BaseModel):
    id: int
    state: Literal["running", "done", "failed"]
    received_bytes: int
    size_bytes: int
    message: str = ""


def log_path(services: Services, log_id: int) -> Path:
    return services.settings.vehicle_logs_dir / f"log_{log_id}.ulg"


def _onboard_log(e: LogEntry) -> OnboardLog:
    when = (
        datetime.fromtimestamp(e.time_utc, UTC).isoformat(timespec="seconds")
        if e.time_utc > 0
        else None
    )
    return OnboardLog(id=e.id, time_utc=when, size_bytes=e.size_bytes)


@router.get("")
async def list_logs(link: ConnectedLinkDep) -> list[OnboardLog]:
    return [_onboard_log(e) for e in await link.logs.get_entries()]


def _status(services: Services, log_id: int) -> LogDownloadStatus | None:
    dl = services.link.logs.status(log_id)
    if dl is None:
        if log_path(services, log_id).is_file():  # downloaded by an earlier run
            size = log_path(services, log_id).stat().st_size
            return LogDownloadStatus(id=log_id, state="done", received_bytes=size, size_bytes=size)
        return None
    state: Literal["running", "done", "failed"] = (
        "done" if dl.state == "done" else "failed" if dl.state == "failed" else "running"
    )
    return LogDownloadStatus(
        id=log_id,
        state=state,
        received_bytes=dl.received_bytes,
        size_bytes=dl.size_bytes,
        message=dl.message,
    )


@router.post("/{log_id}/download", dependencies=[Authorized])
async def start_download(services: ServicesDep, log_id: LogId) -> LogDownloadStatus:
    current = services.link.logs.status(log_id)
    if current is not None and current.state == "running":
        return _status(services, log_id)  # type: ignore[return-value]
    link = connected_link(services)  # after the running check: its status needs no vehicle
    size = (await link.logs.entry(log_id)).size_bytes

    async def job() -> None:
        try:
            await link.logs.download(log_id, log_path(services, log_id), size_bytes=size)
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # the status carries the failure
            log.warning("download of onboard log %d failed: %s", log_id, exc)

    task = asyncio.get_running_loop().create_task(job())
    services.background.add(task)
    task.add_done_callback(services.background.discard)
    await asyncio.sleep(0)  # let the job register its progress record
    status = _status(services, log_id)
    return status or LogDownloadStatus(
        id=log_id, state="running", received_bytes=0, size_bytes=size
    )


@router.get("/{log_id}/download")
def download_status(services: ServicesDep, log_id: LogId) -> LogDownloadStatus:
    status = _status(services, log_id)
    if status is None:
        raise HTTPException(status_code=404, detail=f"no download of onboard log {log_id} started")
    return status


@router.get("/{log_id}/file", response_class=FileResponse)
def log_file(services: ServicesDep, log_id: LogId) -> FileResponse:
    status = _status(services, log_id)
    if status is None or status.state != "done":
        state = "not started" if status is None else status.state
        raise HTTPException(
            status_code=404, detail=f"onboard log {log_id} is not downloaded (download {state})"
        )
    return FileResponse(
        log_path(services, log_id),
        media_type="application/octet-stream",
        filename=f"log_{log_id}.ulg",
    )
