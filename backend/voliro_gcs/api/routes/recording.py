"""Manual start/stop of the MCAP recording (it also starts on arm and stops on disarm)."""

from __future__ import annotations

from fastapi import APIRouter
from pydantic import BaseModel

from voliro_gcs.api.deps import Authorized, ServicesDep

router = APIRouter(prefix="/recording", tags=["recording"])


class RecordingStatus(BaseModel):
    recording: bool
    flight_id: str | None


def _status(services: ServicesDep) -> RecordingStatus:
    rec = services.recorder
    return RecordingStatus(recording=bool(rec.active), flight_id=rec.flight_id)


@router.get("")
def recording_status(services: ServicesDep) -> RecordingStatus:
    return _status(services)


@router.post("/start", dependencies=[Authorized])
async def start(services: ServicesDep) -> RecordingStatus:
    """Start recording now (no-op while a recording runs)."""
    if not services.recorder.active:
        await services.recorder.start_manual()
    return _status(services)


@router.post("/stop", dependencies=[Authorized])
async def stop(services: ServicesDep) -> RecordingStatus:
    """Stop the running recording (no-op when none runs); the flight is catalogued."""
    if services.recorder.active:
        await services.recorder.stop_manual()
    return _status(services)
