"""Manual start/stop of the MCAP recording (it also starts on arm and stops on disarm), and
its state: "recording", "idle", or "error" after a write error (disk full, ...)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, HTTPException
from pydantic import BaseModel

from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.recorder import FlightRecorder

router = APIRouter(prefix="/recording", tags=["recording"])

HTTP_INSUFFICIENT_STORAGE = 507


class RecordingStatus(BaseModel):
    """``state`` "error": the last recording ended on a write error; ``error`` is the OSError's
    message, ``flight_id`` and ``path`` its file (kept, catalogued as "error"), until the next
    recording starts."""

    recording: bool
    flight_id: str | None
    state: Literal["idle", "recording", "error"] = "idle"
    error: str | None = None
    path: str | None = None


def recording_status_of(rec: FlightRecorder) -> RecordingStatus:
    if rec.active:
        return RecordingStatus(recording=True, flight_id=rec.flight_id, state="recording")
    if rec.error is not None:
        e = rec.error
        return RecordingStatus(
            recording=False, flight_id=e.flight_id, state="error", error=e.error, path=e.path
        )
    return RecordingStatus(recording=False, flight_id=None)


@router.get("")
def recording_status(services: ServicesDep) -> RecordingStatus:
    return recording_status_of(services.recorder)


@router.post("/start", dependencies=[Authorized])
async def start(services: ServicesDep) -> RecordingStatus:
    """Start recording now (no-op while a recording runs); 507 when the file cannot be
    written (the state then reads "error")."""
    if not services.recorder.active:
        try:
            await services.recorder.start_manual()
        except OSError as exc:
            raise HTTPException(
                status_code=HTTP_INSUFFICIENT_STORAGE,
                detail=f"recording not started: cannot write {exc.filename or 'the file'}: "
                f"{exc.strerror or exc}",
            ) from exc
    return recording_status_of(services.recorder)


@router.post("/stop", dependencies=[Authorized])
async def stop(services: ServicesDep) -> RecordingStatus:
    """Stop the running recording (no-op when none runs); the flight is catalogued."""
    if services.recorder.active:
        await services.recorder.stop_manual()
    return recording_status_of(services.recorder)
