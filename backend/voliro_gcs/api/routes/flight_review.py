"""The flight review of a recorded or imported flight: ``GET /flights/{id}/review``
(docs/api.md FlightReview; analysis/review.py). Cached per file: a changed file (its size or
modification time) is reviewed again."""

from __future__ import annotations

import asyncio
from collections import OrderedDict
from pathlib import Path
from typing import Any

from fastapi import APIRouter, HTTPException

from voliro_gcs.analysis.review_models import FlightReview
from voliro_gcs.api.deps import ServicesDep
from voliro_gcs.api.routes.flights import flight_or_404

router = APIRouter(prefix="/flights", tags=["flights"])
CACHE_FLIGHTS = 16
_cache: OrderedDict[tuple[str, int, int], FlightReview] = OrderedDict()


def _review(path: Path) -> FlightReview:
    from voliro_gcs.analysis.review import compute_review  # numpy/mcap: imported on use

    return compute_review(path)


@router.get("/{flight_id}/review", responses={200: {"model": FlightReview}})
async def flight_review(services: ServicesDep, flight_id: str) -> Any:
    from voliro_gcs.analysis import ReportError

    flight_or_404(services, flight_id)
    if services.recorder.active and services.recorder.flight_id == flight_id:
        raise HTTPException(status_code=409, detail=f"flight {flight_id} is still recording")
    path = services.catalog.path_of(flight_id)
    if not path.is_file():
        raise HTTPException(
            status_code=404, detail=f"the MCAP file of flight {flight_id} is missing"
        )
    st = path.stat()
    key = (str(path), st.st_size, st.st_mtime_ns)
    review = _cache.get(key)
    if review is None:
        try:
            review = await asyncio.to_thread(_review, path)
        except ReportError as exc:
            raise HTTPException(
                status_code=422, detail=f"flight {flight_id}: the review cannot be made: {exc}"
            ) from None
        _cache[key] = review
        while len(_cache) > CACHE_FLIGHTS:
            _cache.popitem(last=False)
    return review
