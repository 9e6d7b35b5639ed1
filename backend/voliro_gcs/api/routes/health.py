"""Health and token check."""

from __future__ import annotations

from functools import cache
from importlib.metadata import PackageNotFoundError, version
from typing import Annotated

from fastapi import APIRouter, Header, Request
from pydantic import BaseModel

from voliro_gcs.api.deps import ServicesDep, bearer_token, token_valid
from voliro_gcs.api.routes.recording import RecordingStatus, recording_status_of

router = APIRouter(tags=["health"])


@cache  # reading the installed metadata costs milliseconds; it does not change while we run
def package_version() -> str:
    try:
        return version("voliro-gcs")
    except PackageNotFoundError:  # running from a source tree without metadata
        return "0+unknown"


class LinkSummary(BaseModel):
    state: str
    url: str


class Health(BaseModel):
    """``status`` "degraded" while the recording is in its error state (``recording``);
    ``unrecognised_flight_files``: files in flights/ that recovery left untouched because
    they are not MCAP (docs/operations.md)."""

    status: str
    version: str
    link: LinkSummary
    viser_url: str | None
    recording: RecordingStatus
    unrecognised_flight_files: list[str] = []


class AuthCheck(BaseModel):
    valid: bool


@router.get("/health")
async def health(services: ServicesDep, request: Request) -> Health:
    tracker = services.link.state  # the link's state only: no snapshot of the whole vehicle
    viser_url = None
    if services.scene is not None and services.scene.server is not None:
        # The browser reaches the 3D view on the host it reached us on (LAN, docker, loopback).
        viser_url = services.scene.url(request.url.hostname)
    recording = recording_status_of(services.recorder)
    return Health(
        status="degraded" if recording.state == "error" else "ok",
        version=package_version(),
        link=LinkSummary(state=tracker.link_state, url=tracker.link_url),
        viser_url=viser_url,
        recording=recording,
        unrecognised_flight_files=list(services.recorder.unrecognised_files),
    )


@router.get("/auth/check")
async def auth_check(
    services: ServicesDep, authorization: Annotated[str | None, Header()] = None
) -> AuthCheck:
    return AuthCheck(valid=token_valid(services, bearer_token(authorization)))
