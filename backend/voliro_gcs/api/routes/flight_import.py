"""Flights from PX4 ULog files: ``POST /flights/import`` and the original's download.

The upload is streamed to a temporary file in the flights directory (at most
``max_import_bytes``; a ULog is hundreds of MB, far over the trajectory upload limit), then
``imports.import_ulog`` converts, reports (in the analysis process, as a recorded flight) and
catalogues it; the temporary file is removed whatever happens.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
from pathlib import Path
from typing import Annotated, Any

from fastapi import APIRouter, Header, HTTPException, Response, UploadFile
from fastapi.responses import JSONResponse

from voliro_gcs.api.deps import Authorized, ServicesDep
from voliro_gcs.api.routes.flights import file_response, flight_or_404
from voliro_gcs.api.services import Services
from voliro_gcs.catalog import FlightSummary

router = APIRouter(prefix="/flights", tags=["flights"])
UPLOAD_CHUNK_BYTES = 1024 * 1024


def _import(services: Services, upload: Path, name: str) -> FlightSummary:
    from voliro_gcs.imports import import_ulog  # pyulog: imported on first use

    summary: FlightSummary = import_ulog(
        upload,
        services.settings.flights_dir,
        services.catalog,
        services.model,
        report=services.analysis.compute_report,
        original_name=name,
    )
    return summary


@router.post(
    "/import",
    status_code=201,
    dependencies=[Authorized],
    responses={
        201: {"model": FlightSummary},
        413: {"description": "file too large"},
        422: {"description": "not an importable ULog (empty, truncated, broken, no pose)"},
        507: {"description": "the flight could not be written"},
    },
)
async def import_flight(services: ServicesDep, file: UploadFile) -> Any:
    from voliro_gcs.imports import UlogImportError

    limit = services.settings.max_import_bytes
    flights_dir = services.settings.flights_dir
    flights_dir.mkdir(parents=True, exist_ok=True)
    upload = flights_dir / f".upload-{secrets.token_hex(6)}.ulg.importing"
    name = Path(file.filename or "upload.ulg").name
    try:
        size = 0
        with open(upload, "wb") as out:
            while chunk := await file.read(UPLOAD_CHUNK_BYTES):
                size += len(chunk)
                if size > limit:
                    raise HTTPException(
                        status_code=413,
                        detail=f"file is larger than the import limit of {limit} bytes",
                    )
                out.write(chunk)
        summary = await asyncio.to_thread(_import, services, upload, name)
    except UlogImportError as exc:
        raise HTTPException(status_code=422, detail=str(exc)) from None
    except OSError as exc:
        raise HTTPException(
            status_code=507, detail=f"the flight could not be written: {exc.strerror}"
        ) from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            upload.unlink()
    return JSONResponse(status_code=201, content=summary.model_dump(mode="json"))


@router.get(
    "/{flight_id}/ulog",
    responses={206: {"description": "partial content"}, 404: {"description": "no original"}},
)
def download_ulog(
    services: ServicesDep,
    flight_id: str,
    range_header: Annotated[str | None, Header(alias="Range")] = None,
) -> Response:
    """The original ULog of an imported flight (404 for a recorded one)."""
    flight = flight_or_404(services, flight_id)
    path = services.catalog.path_of(flight_id).with_suffix(".ulg")
    if flight.source != "ulog" or not path.is_file():
        raise HTTPException(
            status_code=404, detail=f"flight {flight_id} has no original ULog (not imported)"
        )
    return file_response(path, f"{flight_id}.ulg", range_header)
