"""Vehicle state: GET /api/state and the WebSocket telemetry stream."""

from __future__ import annotations

import asyncio
import contextlib
import time

from fastapi import APIRouter, WebSocket, WebSocketDisconnect, status

from voliro_gcs.api.deps import ServicesDep
from voliro_gcs.api.services import Services
from voliro_gcs.state.models import VehicleState

router = APIRouter(tags=["state"])
telemetry_router = APIRouter(tags=["state"])

RATE_MIN_HZ = 1.0
RATE_MAX_HZ = 100.0
DEFAULT_RATE_HZ = 20.0
PHASE_GAIN = 0.05  # fraction of the data's phase offset the frame schedule follows per frame


@router.get("/state")
def get_state(services: ServicesDep) -> VehicleState:
    return services.vehicle_state()


def parse_rate(raw: str | None) -> float:
    if raw is None:
        return DEFAULT_RATE_HZ
    try:
        rate = float(raw)
    except ValueError:
        raise ValueError(f"rate_hz {raw!r} is not a number") from None
    if not RATE_MIN_HZ <= rate <= RATE_MAX_HZ:
        raise ValueError(f"rate_hz {rate:g} is outside {RATE_MIN_HZ:g}..{RATE_MAX_HZ:g} Hz")
    return rate


@telemetry_router.websocket("/ws/telemetry")
async def telemetry(websocket: WebSocket) -> None:
    """One VehicleState JSON text frame per period (1/rate_hz).

    A frame goes out as soon as a new vehicle pose arrives (within the rate), so the latency
    from the vehicle is the processing time, not up to one period; without new data frames
    still come at the rate (link state, last-heartbeat age).
    """
    try:
        rate_hz = parse_rate(websocket.query_params.get("rate_hz"))
    except ValueError as exc:
        # accept first: a close before the handshake reaches the client as a bare HTTP 403
        await websocket.accept()
        await websocket.close(code=status.WS_1008_POLICY_VIOLATION, reason=str(exc))
        return
    services = get_services_ws(websocket)
    if services is None:
        await websocket.close(code=status.WS_1013_TRY_AGAIN_LATER, reason="starting up")
        return
    await websocket.accept()
    period_s = 1.0 / rate_hz
    updated = services.notifier.subscribe()
    receiver = asyncio.ensure_future(_drain(websocket))
    try:
        # One frame per slot of 1/rate_hz, sent the moment fresh vehicle data arrives within
        # the slot's window, else at the window's end (so frames come at the rate even when
        # the vehicle is silent). The slot centres drift slowly (PHASE_GAIN) toward where data
        # arrives, so the frames lock onto the pose stream's phase and its clock drift; a
        # fixed schedule could sit just behind each pose and add up to a period of latency.
        centre = time.monotonic() + 0.5 * period_s
        while not receiver.done():
            window_start, window_end = centre - 0.5 * period_s, centre + 0.5 * period_s
            now = time.monotonic()
            if now < window_start:
                await asyncio.sleep(window_start - now)
            fresh = False
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(
                    updated.wait(), timeout=max(0.0, window_end - time.monotonic())
                )
                fresh = True
            updated.clear()
            await websocket.send_text(services.vehicle_state().model_dump_json())
            now = time.monotonic()
            if fresh:
                centre += period_s + PHASE_GAIN * (now - centre)
            else:
                centre += period_s
            if now - centre > period_s:  # fell far behind (stalled client): restart the grid
                centre = now + 0.5 * period_s
    except (WebSocketDisconnect, RuntimeError):
        pass  # client went away mid-send
    finally:
        services.notifier.unsubscribe(updated)
        receiver.cancel()


def get_services_ws(websocket: WebSocket) -> Services | None:
    services: Services | None = getattr(websocket.app.state, "services", None)
    return services


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) client frames so a close is noticed at once."""
    try:
        while True:
            await websocket.receive_text()
    except (WebSocketDisconnect, RuntimeError):
        return

