"""Trajectories: upload (validated by voliro_core.trajectory), list, preview, delete, execute."""

from __future__ import annotations

import asyncio
from typing import Annotated, Any

from fastapi import APIRouter, HTTPException, Query, Response, UploadFile
from fastapi.responses import JSONResponse
from voliro_core.trajectory import Trajectory, TrajectoryIssue

from voliro_gcs.api.deps import Authorized, ServicesDep, connected_link
from voliro_gcs.api.errors import MAX_SENTENCE_CHARS, capped, truncate
from voliro_gcs.state.clock import slow_clock_refusal
from voliro_gcs.state.models import ExecutorStatus
from voliro_gcs.trajectories import (
    BuiltinReadOnlyError,
    ExecutorBusyError,
    TrajectoryInvalidError,
    TrajectoryNotFoundError,
    TrajectoryPreview,
    TrajectoryStorageError,
    TrajectorySummary,
    UploadRejectedError,
)
from voliro_gcs.trajectories.store import preview as make_preview

router = APIRouter(prefix="/trajectories", tags=["trajectories"])
UPLOAD_CHUNK_BYTES = 256 * 1024
PREVIEW_MAX_POINTS = 5000


def _summary_or_404(services: ServicesDep, traj_id: str) -> TrajectorySummary:
    try:
        return services.store.get(traj_id)
    except TrajectoryNotFoundError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None


def _load_or_409(services: ServicesDep, traj_id: str) -> Trajectory:
    try:
        return services.store.load(traj_id)
    except TrajectoryStorageError as exc:
        raise HTTPException(status_code=409, detail=str(exc.strerror)) from None


def issues_body(exc: TrajectoryInvalidError) -> dict[str, Any]:
    """The 422 body: the first issues (each sentence capped), then one "and N more" entry."""
    total = len(exc.issues)
    listed = capped(
        exc.issues,
        lambda n: TrajectoryIssue(None, "issues", f"and {n} more not listed ({total} in total)"),
    )
    return {
        "detail": {
            "message": truncate(exc.message, 2 * MAX_SENTENCE_CHARS),
            "issues": [
                {
                    "index": i.index,
                    "field": truncate(i.field, 80),
                    "message": truncate(i.message),
                    "limit": None if i.limit is None else truncate(i.limit, 80),
                    "t_s": i.t_s,
                }
                for i in listed
            ],
        }
    }


@router.get("")
def list_trajectories(services: ServicesDep) -> list[TrajectorySummary]:
    return services.store.list()


@router.post(
    "",
    status_code=201,
    dependencies=[Authorized],
    responses={
        201: {"model": TrajectorySummary},
        413: {"description": "file too large"},
        422: {"description": "invalid"},
    },
)
async def upload_trajectory(services: ServicesDep, file: UploadFile) -> Any:
    limit = services.settings.max_upload_bytes
    chunks: list[bytes] = []
    size = 0
    while chunk := await file.read(UPLOAD_CHUNK_BYTES):
        size += len(chunk)
        if size > limit:
            raise HTTPException(
                status_code=413, detail=f"file is larger than the upload limit of {limit} bytes"
            )
        chunks.append(chunk)
    filename = file.filename or ""
    if not filename:
        raise HTTPException(status_code=422, detail="the uploaded file has no name")
    data = b"".join(chunks)
    try:
        # parsing and the envelope check take a while on long files: off the event loop
        summary = await asyncio.to_thread(services.store.add, filename, data)
    except UploadRejectedError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    except TrajectoryInvalidError as exc:
        return JSONResponse(status_code=422, content=issues_body(exc))
    except TrajectoryStorageError as exc:
        raise HTTPException(status_code=507, detail=str(exc.strerror)) from None
    return JSONResponse(status_code=201, content=summary.model_dump(mode="json"))


@router.get("/{traj_id}")
def get_trajectory(services: ServicesDep, traj_id: str) -> TrajectorySummary:
    return _summary_or_404(services, traj_id)


@router.get("/{traj_id}/preview")
def preview_trajectory(
    services: ServicesDep,
    traj_id: str,
    n: Annotated[int, Query(ge=2, le=PREVIEW_MAX_POINTS)] = 300,
) -> TrajectoryPreview:
    _summary_or_404(services, traj_id)
    return make_preview(_load_or_409(services, traj_id), n)


@router.post("/{traj_id}/show", status_code=204, dependencies=[Authorized])
def show_trajectory(services: ServicesDep, traj_id: str) -> Response:
    """Draw the trajectory's planned path in the 3D view, to preview it before flight."""
    _summary_or_404(services, traj_id)
    if services.executor.running:
        raise HTTPException(
            status_code=409, detail="a trajectory is being flown: the 3D view shows its path"
        )
    services.show_planned(_load_or_409(services, traj_id))
    return Response(status_code=204)


@router.delete("/{traj_id}", status_code=204, dependencies=[Authorized])
def delete_trajectory(services: ServicesDep, traj_id: str) -> Response:
    _summary_or_404(services, traj_id)
    if services.executor.running and services.executor.status.trajectory_id == traj_id:
        raise HTTPException(status_code=409, detail=f"trajectory {traj_id!r} is being flown")
    try:
        services.store.delete(traj_id)
    except BuiltinReadOnlyError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    return Response(status_code=204)


@router.post("/{traj_id}/execute", dependencies=[Authorized])
async def execute_trajectory(services: ServicesDep, traj_id: str) -> ExecutorStatus:
    _summary_or_404(services, traj_id)
    connected_link(services)
    state = services.vehicle_state()
    if not state.armed:
        raise HTTPException(status_code=409, detail="the vehicle is not armed")
    if state.landed is not False:
        raise HTTPException(status_code=409, detail="the vehicle is not airborne; take off first")
    min_rate = services.settings.min_vehicle_clock_rate
    rate = state.clock.rate
    refusal = None if rate is None else slow_clock_refusal(rate, min_rate)
    if refusal is not None:  # the setpoints are timed by our clock (state/clock.py)
        raise HTTPException(status_code=409, detail=refusal)
    traj = _load_or_409(services, traj_id)
    try:
        return services.executor.execute(traj_id, traj)
    except ExecutorBusyError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
