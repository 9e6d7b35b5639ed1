"""Vehicle state: GET /api/state and the WebSocket telemetry stream."""

from __future__ import annotations

import asyncio

from fastapi import APIRouter, Response, WebSocket, WebSocketDisconnect, status

from voliro_gcs.api.deps import ServicesDep
from voliro_gcs.api.services import Services
from voliro_gcs.api.telemetry import ClientSlot
from voliro_gcs.state.models import VehicleState

router = APIRouter(tags=["state"])
telemetry_router = APIRouter(tags=["state"])

RATE_MIN_HZ = 1.0
RATE_MAX_HZ = 100.0
DEFAULT_RATE_HZ = 20.0


@router.get("/state", response_model=VehicleState)
async def get_state(services: ServicesDep) -> Response:
    # The telemetry hub's latest frame (at most one tick old), the same JSON the WebSocket
    # clients get: N pollers cost one snapshot per tick. (A comment: a docstring would become
    # the OpenAPI description.)
    return Response(services.telemetry.latest().body, media_type="application/json")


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
    """One VehicleState JSON text frame per period (1/rate_hz), from the telemetry hub.

    A frame goes out as soon as a new vehicle pose arrives (within the rate), so the latency
    from the vehicle is the processing time, not up to one period; without new data frames
    still come at the rate (link state, last-heartbeat age). Every client of one rate gets the
    same frames; a client that reads slowly gets the latest frame when it is ready, and the
    ones it missed are dropped (api/telemetry.py).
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
    hub = services.telemetry
    slot = hub.subscribe(rate_hz)
    receiver = asyncio.ensure_future(_drain(websocket, slot))
    try:
        while (frame := await slot.next()) is not None:
            await websocket.send_text(frame.body)
    except (WebSocketDisconnect, RuntimeError):
        pass  # client went away mid-send
    finally:
        hub.unsubscribe(slot)
        receiver.cancel()


def get_services_ws(websocket: WebSocket) -> Services | None:
    services: Services | None = getattr(websocket.app.state, "services", None)
    return services


async def _drain(websocket: WebSocket, slot: ClientSlot) -> None:
    """Read (and ignore) client frames so a close is noticed at once (and the sender woken)."""
    try:
        while True:
            await websocket.receive_text()
    except (WebSocketDisconnect, RuntimeError):
        return
    finally:
        slot.close()
