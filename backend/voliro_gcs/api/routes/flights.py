"""Recorded flights: catalog, MCAP download with HTTP Range, report, delete."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Annotated, Any, Literal

from fastapi import APIRouter, Header, HTTPException, Response
from fastapi.responses import JSONResponse, StreamingResponse
from pydantic import BaseModel

from voliro_gcs.analysis import FlightReport
from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.api.services import Services
from voliro_gcs.catalog import FlightNotFoundError, FlightSummary

router = APIRouter(prefix="/flights", tags=["flights"])
RANGE_RE = re.compile(r"^bytes=(\d*)-(\d*)$")
CHUNK_BYTES = 256 * 1024


def flight_or_404(services: Services, flight_id: str) -> FlightSummary:
    flight: FlightSummary | None = services.catalog.get(flight_id)
    if flight is None:
        raise HTTPException(status_code=404, detail=f"no flight with id {flight_id!r}")
    return flight


def _recording_now(services: Services, flight_id: str) -> bool:
    return bool(services.recorder.active and services.recorder.flight_id == flight_id)


def _mcap_path(services: Services, flight_id: str) -> Path:
    path: Path = services.catalog.path_of(flight_id)
    if not path.is_file():
        raise HTTPException(
            status_code=404, detail=f"the MCAP file of flight {flight_id} is missing"
        )
    return path


@router.get("")
def list_flights(services: ServicesDep) -> list[FlightSummary]:
    flights: list[FlightSummary] = services.catalog.list()
    return flights


@router.get("/{flight_id}")
def get_flight(services: ServicesDep, flight_id: str) -> FlightSummary:
    return flight_or_404(services, flight_id)


def parse_range(header: str, size: int) -> tuple[int, int]:
    """(start, end inclusive) of a single ``bytes=`` range; ValueError when unsatisfiable."""
    m = RANGE_RE.match(header.strip())
    if m is None:
        raise ValueError(f"Range {header!r} is not a single 'bytes=start-end' range")
    first, last = m.group(1), m.group(2)
    if not first and not last:
        raise ValueError("Range 'bytes=-' names no bytes")
    if not first:  # suffix: the last N bytes
        n = int(last)
        if n == 0:
            raise ValueError("Range asks for the last 0 bytes")
        return max(0, size - n), size - 1
    start = int(first)
    end = int(last) if last else size - 1
    if start >= size or end < start:
        raise ValueError(f"Range {header!r} is outside the file of {size} bytes")
    return start, min(end, size - 1)


def _iter_file(path: Path, start: int, length: int) -> Iterator[bytes]:
    with open(path, "rb") as f:
        f.seek(start)
        remaining = length
        while remaining > 0:
            chunk = f.read(min(CHUNK_BYTES, remaining))
            if not chunk:
                return
            remaining -= len(chunk)
            yield chunk


@router.get(
    "/{flight_id}/mcap",
    response_class=StreamingResponse,
    responses={206: {"description": "partial content"}, 416: {"description": "bad range"}},
)
def download_mcap(
    services: ServicesDep,
    flight_id: str,
    range_header: Annotated[str | None, Header(alias="Range")] = None,
) -> Response:
    flight_or_404(services, flight_id)
    return file_response(_mcap_path(services, flight_id), f"{flight_id}.mcap", range_header)


def file_response(path: Path, filename: str, range_header: str | None) -> Response:
    """The file, whole or the single byte range asked for (206; 416 when unsatisfiable)."""
    size = os.path.getsize(path)
    headers = {
        "Accept-Ranges": "bytes",
        "Content-Disposition": f'attachment; filename="{filename}"',
    }
    if range_header is None:
        headers["Content-Length"] = str(size)
        return StreamingResponse(
            _iter_file(path, 0, size), media_type="application/octet-stream", headers=headers
        )
    try:
        start, end = parse_range(range_header, size)
    except ValueError as exc:
        return JSONResponse(
            status_code=416,
            content={"detail": str(exc)},
            headers={"Content-Range": f"bytes */{size}"},
        )
    length = end - start + 1
    headers["Content-Range"] = f"bytes {start}-{end}/{size}"
    headers["Content-Length"] = str(length)
    return StreamingResponse(
        _iter_file(path, start, length),
        status_code=206,
        media_type="application/octet-stream",
        headers=headers,
    )


class ReportProgress(BaseModel):
    """202 of ``GET /api/flights/{id}/report`` with ``Prefer: respond-async``: not ready yet."""

    state: Literal["computing"] = "computing"
    progress: float  # fraction done, 0..1


# Documented, not a response_model: the cached report's JSON is sent as it is.
@router.get(
    "/{flight_id}/report",
    responses={200: {"model": FlightReport}, 202: {"model": ReportProgress}},
)
async def flight_report(
    services: ServicesDep,
    flight_id: str,
    prefer: Annotated[str | None, Header()] = None,
) -> Any:
    """The flight's report (200). Computed once per recording and cached on disk; without a
    cached copy the request waits for it, unless it sends ``Prefer: respond-async`` (RFC 7240):
    then 202 with the progress while it is being computed (poll again, ``Retry-After``)."""
    flight_or_404(services, flight_id)
    if _recording_now(services, flight_id):
        raise HTTPException(status_code=409, detail=f"flight {flight_id} is still recording")
    path = _mcap_path(services, flight_id)
    # heavy (numpy/mcap): imported on first use
    from voliro_gcs.analysis import ReportError
    from voliro_gcs.analysis.worker import AnalysisWorkerError

    jobs = services.report_jobs
    try:
        if prefer is not None and "respond-async" in prefer.lower():
            got = await jobs.poll(flight_id, path)
            if isinstance(got, float):
                return JSONResponse(
                    ReportProgress(progress=got).model_dump(),
                    status_code=202,
                    headers={"Retry-After": "1"},
                )
        else:
            got = await jobs.get(flight_id, path)
    except ReportError as exc:  # a truncated or foreign file: say what is wrong with it
        raise HTTPException(
            status_code=422, detail=f"flight {flight_id}: the report cannot be made: {exc}"
        ) from None
    except AnalysisWorkerError as exc:
        raise HTTPException(
            status_code=503, detail=f"flight {flight_id}: the report was not made: {exc}"
        ) from None
    return Response(content=got, media_type="application/json")


@router.delete("/{flight_id}", status_code=204, dependencies=[Authorized])
def delete_flight(services: ServicesDep, flight_id: str) -> Response:
    flight_or_404(services, flight_id)
    if _recording_now(services, flight_id):
        raise HTTPException(status_code=409, detail=f"flight {flight_id} is still recording")
    try:
        services.catalog.delete(flight_id)  # the row and the file, both or neither
    except FlightNotFoundError:
        raise HTTPException(status_code=404, detail=f"no flight with id {flight_id!r}") from None
    except ValueError as exc:
        raise HTTPException(status_code=409, detail=str(exc)) from None
    services.report_jobs.forget(flight_id)
    return Response(status_code=204)
