"""One APIRouter per resource; ``ROUTERS`` is the order they are mounted under /api."""

from fastapi import APIRouter

from voliro_gcs.api.routes import (
    analysis,
    campaigns,
    commands,
    executor,
    flight_import,
    flight_review,
    flights,
    health,
    link,
    messages,
    params,
    recording,
    state,
    trajectories,
    vehicle_logs,
)

ROUTERS: tuple[APIRouter, ...] = (
    health.router,
    state.router,
    link.router,
    commands.router,
    params.router,
    trajectories.router,
    executor.router,
    recording.router,
    flight_import.router,
    flight_review.router,
    flights.router,
    vehicle_logs.router,
    analysis.router,
    messages.router,
    campaigns.router,
)
