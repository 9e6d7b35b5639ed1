"""FastAPI dependencies (``Annotated``): settings, the running services, a connected link,
bearer-token auth.

The ones that only read app state are ``async``: FastAPI runs a sync dependency in its thread
pool, a thread hop per request that cost more than the whole lookup.
"""

from __future__ import annotations

import secrets
from typing import Annotated

from fastapi import Depends, Header, HTTPException, Request

from voliro_gcs.api.services import Services
from voliro_gcs.link import MavlinkLink
from voliro_gcs.settings import Settings


async def get_settings(request: Request) -> Settings:
    settings: Settings = request.app.state.settings
    return settings


async def get_services(request: Request) -> Services:
    services: Services | None = getattr(request.app.state, "services", None)
    if services is None:
        raise HTTPException(status_code=503, detail="the ground station is starting up")
    return services


SettingsDep = Annotated[Settings, Depends(get_settings)]
ServicesDep = Annotated[Services, Depends(get_services)]


def connected_link(services: ServicesDep) -> MavlinkLink:
    """The link while a vehicle is connected; 409 naming the link's state otherwise.

    FastAPI solves dependencies before it validates the path and the body, so a route whose
    bad input must get its 422 whatever the link's state calls this after its own checks
    instead of depending on it.
    """
    link = services.link
    if link.link_state != "connected":
        raise HTTPException(status_code=409, detail=f"no vehicle: the link is {link.link_state}")
    return link


ConnectedLinkDep = Annotated[MavlinkLink, Depends(connected_link)]


def bearer_token(authorization: str | None) -> str | None:
    """The token of an ``Authorization: Bearer <token>`` header, None when absent."""
    if authorization is None:
        return None
    scheme, _, value = authorization.strip().partition(" ")
    if scheme.lower() != "bearer" or not value.strip():
        return None
    return value.strip()


def token_valid(services: Services, token: str | None) -> bool:
    return token is not None and secrets.compare_digest(
        token.encode("utf-8"), services.token.encode("utf-8")
    )


async def require_token(
    services: ServicesDep,
    authorization: Annotated[str | None, Header()] = None,
) -> None:
    """401 without a bearer token, 403 with a wrong one (docs/api.md)."""
    token = bearer_token(authorization)
    if token is None:
        raise HTTPException(
            status_code=401,
            detail="this endpoint needs 'Authorization: Bearer <token>' (see DATA_DIR/token)",
            headers={"WWW-Authenticate": "Bearer"},
        )
    if not token_valid(services, token):
        raise HTTPException(status_code=403, detail="the bearer token is not valid")


Authorized = Depends(require_token)
