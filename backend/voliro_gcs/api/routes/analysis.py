"""Vehicle analysis maps over hover orientations (voliro_core.analysis), computed once per n."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query
from pydantic import BaseModel
from voliro_core.model import VehicleModel

from voliro_gcs.analysis.worker import AnalysisWorkerError
from voliro_gcs.api.deps import ServicesDep

router = APIRouter(prefix="/analysis", tags=["analysis"])
MAPS_MAX_DIRECTIONS = 20000


class AnalysisMaps(BaseModel):
    """Over unit directions of the desired body force (the hover orientations):
    force envelope of the allocator and of the physical actuators (N), condition number of the
    allocation without and with singularity handling, hover power (W), eta_P and eta_f."""

    directions: list[list[float]]
    force_envelope_n: list[float]
    force_envelope_physical_n: list[float]
    cond_plain: list[float]
    cond_handled: list[float]
    hover_power_w: list[float]
    eta_p: list[float]
    eta_f: list[float]


def compute_maps(model: VehicleModel, n: int) -> AnalysisMaps:
    """The maps over ``n`` directions (run in the analysis process: seconds of numpy)."""
    import numpy as np
    from voliro_core import analysis

    dirs = np.asarray(analysis.fibonacci_sphere(n), dtype=np.float64)
    hover = analysis.hover_efficiency(model, dirs)

    def floats(values: object) -> list[float]:
        arr = np.asarray(values, dtype=np.float64).ravel()
        # JSON has no inf/nan: a non-finite value (the condition number of a rank-deficient
        # direction) is sent as -1, as docs/api.md says.
        return [float(v) if np.isfinite(v) else -1.0 for v in arr]

    return AnalysisMaps(
        directions=dirs.tolist(),
        force_envelope_n=floats(analysis.force_envelope_allocator(model, dirs)),
        force_envelope_physical_n=floats(analysis.force_envelope_physical(model, dirs)),
        cond_plain=floats(analysis.condition_map(model, dirs, False)),
        cond_handled=floats(analysis.condition_map(model, dirs, True)),
        hover_power_w=floats(hover.power_w),
        eta_p=floats(hover.eta_p),
        eta_f=floats(hover.eta_f),
    )


@router.get("/maps")
async def maps(
    services: ServicesDep, n: Annotated[int, Query(ge=12, le=MAPS_MAX_DIRECTIONS)] = 2000
) -> AnalysisMaps:
    async with services.maps_lock:
        cached: AnalysisMaps | None = services.maps_cache.get(n)
        if cached is None:
            try:
                cached = await services.analysis.run_async(compute_maps, services.model, n)
            except AnalysisWorkerError as exc:
                raise HTTPException(status_code=503, detail=f"maps not made: {exc}") from None
            services.maps_cache[n] = cached
    return cached
