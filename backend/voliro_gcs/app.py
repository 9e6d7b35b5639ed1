"""FastAPI app factory: ``create_app(settings)``; the lifespan starts and stops every service.

Nothing happens at import or in ``create_app`` beyond building the route table: the data
directory, token, catalog, recorder (with crash recovery), link, scene and executor are all
started in the lifespan and stopped in reverse order, so tests can build many apps at once.
"""

from __future__ import annotations

import asyncio
import logging
import sys
from collections.abc import AsyncIterator
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI, HTTPException
from fastapi.responses import FileResponse
from voliro_core.model import VehicleModel

from voliro_gcs.analysis.worker import AnalysisWorker
from voliro_gcs.api.errors import (
    BodySizeLimit,
    install_error_handlers,
    install_link_error_handlers,
)
from voliro_gcs.api.routes import ROUTERS
from voliro_gcs.api.routes.state import telemetry_router
from voliro_gcs.api.security import install_web_security
from voliro_gcs.api.services import Services
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.link import MavlinkLink
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.scene import VehicleScene, ViewAccess, scene_input_from_state
from voliro_gcs.settings import Settings, ensure_token
from voliro_gcs.trajectories import TrajectoryStore

log = logging.getLogger(__name__)
POSE_MESSAGE = "LOCAL_POSITION_NED"  # the scene redraws when the vehicle's pose arrives
# The setpoint stream's thread waits about this long for the GIL when it wakes (Python's
# default is 5 ms): with two GIL-hungry threads in the process its gaps fall from p99 17.6 /
# max 20 ms to p99 6.7 / max 8.9 ms (benchmarks/bench_executor_under_report.py). The e2e
# flights with both cores saturated by other processes: attitude max within 7 % of fly in 10
# of 12 (was 2.3-7x fly's in 3 of 3 with two busy threads).
GIL_SWITCH_INTERVAL_S = 0.001


def _build_services(settings: Settings, token: str, model: VehicleModel) -> Services:
    # opens the database; paths inside the data directory are stored relative to it
    catalog = FlightCatalog(settings.resolved_database_url, root=settings.data_dir)
    link = MavlinkLink(
        settings.link,
        model,
        vehicle_system_id=settings.vehicle_system_id,
        forward=settings.forward or (),
        signing_key=settings.signing_secret,
        lost_after_s=settings.link_lost_after_s,
    )
    analysis = AnalysisWorker()
    recorder = FlightRecorder(
        settings.flights_dir,
        catalog,
        model,
        report=analysis.compute_report,
        end_after_lost_s=settings.recording_end_after_lost_s,
    )
    store = TrajectoryStore(settings.trajectories_dir, model)
    return Services(
        settings=settings,
        token=token,
        model=model,
        link=link,
        catalog=catalog,
        recorder=recorder,
        store=store,
        analysis=analysis,
    )


@asynccontextmanager
async def lifespan(app: FastAPI) -> AsyncIterator[None]:
    settings: Settings = app.state.settings
    settings.data_dir.mkdir(parents=True, exist_ok=True)
    token = ensure_token(settings)
    model = VehicleModel.from_file(settings.vehicle_config)
    switch_interval_s = sys.getswitchinterval()
    sys.setswitchinterval(GIL_SWITCH_INTERVAL_S)
    services = await asyncio.to_thread(_build_services, settings, token, model)
    await asyncio.to_thread(services.store.open)
    await services.start()
    if settings.viser_enabled:
        access = ViewAccess(
            hosts=tuple(settings.resolved_allowed_hosts),
            app_port=settings.port or None,
            extra_origins=tuple(settings.allowed_origins or ()),
        )
        scene = VehicleScene(model, settings.host, settings.viser_port, access=access)
        scene.start(lambda: scene_input_from_state(services.vehicle_state()))
        services.link.add_listener(
            lambda msg, _t: scene.notify() if msg.get_type() == POSE_MESSAGE else None
        )
        services.scene = scene
    app.state.frontend_dir = settings.resolved_frontend_dir
    app.state.services = services
    try:
        yield
    finally:
        app.state.services = None
        await services.executor.stop()
        if services.scene is not None:
            services.scene.stop()
        await services.stop()
        sys.setswitchinterval(switch_interval_s)


def create_app(settings: Settings) -> FastAPI:
    """The ground station's ASGI app (routes per docs/api.md, frontend at /)."""
    app = FastAPI(
        title="VoliroX ground station",
        description="REST/WebSocket API of voliro-gcs (docs/api.md)",
        lifespan=lifespan,
        openapi_url="/api/openapi.json",
        docs_url="/api/docs",
        redoc_url=None,
    )
    app.state.settings = settings
    app.state.services = None
    app.state.frontend_dir = None
    install_error_handlers(app)
    install_link_error_handlers(app)
    app.add_middleware(BodySizeLimit, upload_limit=settings.max_upload_bytes)
    install_web_security(app, settings)  # outermost: a foreign Host gets nothing else
    for router in ROUTERS:
        app.include_router(router, prefix="/api")
    app.include_router(telemetry_router, prefix="/api")
    _mount_frontend(app)
    return app


def _mount_frontend(app: FastAPI) -> None:
    """The built browser app at /: its files as they are, index.html for every other path
    (the app routes client-side), JSON 404 for unknown /api paths."""

    @app.get("/{path:path}", include_in_schema=False)
    def frontend(path: str) -> FileResponse:
        if path == "api" or path.startswith("api/"):
            raise HTTPException(status_code=404, detail=f"no API endpoint /{path}")
        root: Path | None = app.state.frontend_dir
        if root is None:
            raise HTTPException(
                status_code=404,
                detail="the browser app is not built (run `make frontend`, or set frontend_dir)",
            )
        root = root.resolve()
        candidate = (root / path).resolve()
        if path and candidate.is_file() and candidate.is_relative_to(root):
            return FileResponse(candidate)
        return FileResponse(root / "index.html", headers={"Cache-Control": "no-cache"})
