"""The API seams on their own: the link's error families map to their status codes and
detail sentences (docs/api.md), and the connected-link dependency answers 409 without a
vehicle. A small app with the ground station's handlers, no link, no network."""

from __future__ import annotations

from types import SimpleNamespace

import httpx
import pytest
from fastapi import FastAPI
from voliro_gcs.api.deps import ConnectedLinkDep, get_services
from voliro_gcs.api.errors import install_error_handlers, install_link_error_handlers
from voliro_gcs.link import (
    CommandTimeoutError,
    LinkError,
    LinkTimeoutError,
    LogNotFoundError,
    ParamError,
    ParamUnknownError,
)

SENTENCE = "what the link said"
ERRORS: dict[str, tuple[Exception, int, str]] = {
    "link": (LinkError(SENTENCE), 409, SENTENCE),
    "timeout": (LinkTimeoutError(SENTENCE), 504, SENTENCE),
    "command-timeout": (
        CommandTimeoutError(SENTENCE),
        504,
        f"the vehicle did not answer: {SENTENCE}",
    ),
    "param-refused": (ParamError(SENTENCE), 422, SENTENCE),
    "param-unknown": (ParamUnknownError(SENTENCE), 404, SENTENCE),
    "log-not-found": (LogNotFoundError(SENTENCE), 404, SENTENCE),
}


def _app(link_state: str) -> FastAPI:
    app = FastAPI()
    install_error_handlers(app)
    install_link_error_handlers(app)
    link = SimpleNamespace(link_state=link_state)
    app.dependency_overrides[get_services] = lambda: SimpleNamespace(link=link)

    @app.get("/raise/{kind}")
    async def raise_error(kind: str) -> None:
        raise ERRORS[kind][0]

    @app.get("/connected")
    async def connected(link: ConnectedLinkDep) -> str:
        return str(link.link_state)

    return app


async def _get(app: FastAPI, path: str) -> httpx.Response:
    transport = httpx.ASGITransport(app=app)
    async with httpx.AsyncClient(transport=transport, base_url="http://test") as client:
        return await client.get(path)


@pytest.mark.parametrize("kind", list(ERRORS))
async def test_api_link_error_family_answers_its_status_with_the_sentence(kind: str) -> None:
    _, status, detail = ERRORS[kind]
    r = await _get(_app("connected"), f"/raise/{kind}")
    assert r.status_code == status
    assert r.json() == {"detail": detail}


@pytest.mark.parametrize("state", ["waiting", "lost"])
async def test_api_connected_link_without_vehicle_409_names_the_state(state: str) -> None:
    r = await _get(_app(state), "/connected")
    assert r.status_code == 409
    assert r.json() == {"detail": f"no vehicle: the link is {state}"}


async def test_api_connected_link_with_vehicle_yields_the_link() -> None:
    r = await _get(_app("connected"), "/connected")
    assert r.status_code == 200 and r.json() == "connected"
