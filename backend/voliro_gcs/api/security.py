"""The web baseline of the app: Host allowlist, security headers, access log without queries.

- ``install_web_security(app, settings)``: Starlette's TrustedHostMiddleware with the allowed
  hosts (a DNS-rebinding page's ``Host: evil.example`` gets 400 on REST, WebSocket and the
  static files alike) and ``SecurityHeaders`` on every HTTP response.
- ``SecurityHeaders``: a CSP that lets the app's own scripts, styles and WebSocket run and
  embed the 3D view from its own origin (viser's port on the host the browser used), and no
  page embed the app (``frame-ancestors 'none'``: the token sits in localStorage); plus
  ``X-Content-Type-Options: nosniff`` and ``Referrer-Policy: no-referrer``. The API docs page
  (Swagger UI from FastAPI's CDN) gets the same with its CDN allowed.
- ``QuerylessAccessLog``: a logging filter for uvicorn's access log that drops the query
  string (the telemetry WebSocket takes ``?token=...``, which must never reach a log).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from fastapi import FastAPI
from starlette.datastructures import Headers
from starlette.middleware.trustedhost import TrustedHostMiddleware
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from voliro_gcs.scene.gate import HostAllowlist
from voliro_gcs.settings import Settings

DOCS_PATHS = ("/api/docs", "/api/docs/oauth2-redirect")
SWAGGER_CDN = "https://cdn.jsdelivr.net"  # where FastAPI's Swagger UI page loads its code
SWAGGER_FAVICON = "https://fastapi.tiangolo.com"
NO_SOURCE = "'none'"
STATIC_HEADERS = (
    (b"x-content-type-options", b"nosniff"),
    (b"referrer-policy", b"no-referrer"),
)


def content_security_policy(view_origin: str | None, docs: bool = False) -> str:
    """The app's CSP; ``view_origin`` the 3D view's (None: no 3D view, no frames)."""
    script = f"'self' {SWAGGER_CDN} 'unsafe-inline'" if docs else "'self'"
    style = f"'self' {SWAGGER_CDN}" if docs else "'self'"
    img = f"'self' data: {SWAGGER_FAVICON}" if docs else "'self' data: blob:"
    return "; ".join(
        (
            "default-src 'self'",
            f"script-src {script}",
            f"style-src {style}",
            f"img-src {img}",
            "font-src 'self'",
            "connect-src 'self'",  # the API and its WebSocket on this origin (ws: too, CSP 3)
            f"frame-src {view_origin or NO_SOURCE}",
            "frame-ancestors 'none'",
            "base-uri 'none'",
            "form-action 'self'",
            "object-src 'none'",
        )
    )


class SecurityHeaders:
    """ASGI middleware adding the security headers to every HTTP response (see module)."""

    def __init__(self, app: ASGIApp, view_port: Callable[[], int | None]) -> None:
        self.app = app
        self.view_port = view_port  # the 3D view's bound port, None while there is none

    def _view_origin(self, scope: Scope) -> str | None:
        port = self.view_port()
        if port is None:
            return None
        # The host the browser reached us on (TrustedHostMiddleware has checked it), as
        # /api/health's viser_url does: the frame comes from there.
        host = Headers(scope=scope).get("host", "127.0.0.1")
        name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
        if name.startswith("["):  # CSP sources cannot name IPv6 literals: any host, that port
            name = "*"
        return f"http://{name}:{port}"

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        csp = content_security_policy(self._view_origin(scope), docs=scope["path"] in DOCS_PATHS)

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = list(message.get("headers", []))
                headers.append((b"content-security-policy", csp.encode("latin-1")))
                headers.extend(STATIC_HEADERS)
                message = {**message, "headers": headers}
            await send(message)

        await self.app(scope, receive, send_with_headers)


def install_web_security(app: FastAPI, settings: Settings) -> None:
    """Host allowlist outermost (nothing answers a foreign Host), then the headers."""

    def view_port() -> int | None:
        services = app.state.services
        scene = services.scene if services is not None else None
        return scene.port if scene is not None and scene.gate is not None else None

    app.add_middleware(SecurityHeaders, view_port=view_port)
    hosts = HostAllowlist.of(settings.resolved_allowed_hosts).patterns  # IPv6 in brackets
    app.add_middleware(TrustedHostMiddleware, allowed_hosts=list(hosts), www_redirect=False)


class QuerylessAccessLog(logging.Filter):
    """Drops the query string from the request paths in uvicorn's log records: the access
    log's (client, method, path, version, status) and the WebSocket lines of its error log
    ('%s - "WebSocket %s" [accepted]' with the path)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.args, tuple):
            record.args = tuple(_without_query(a) for a in record.args)
        return True


def _without_query(value: object) -> object:
    if isinstance(value, str) and value.startswith("/") and "?" in value:
        return value.split("?", 1)[0]
    return value


def uvicorn_log_config() -> dict[str, Any]:
    """uvicorn's default logging config with ``QuerylessAccessLog`` on both its handlers."""
    from uvicorn.config import LOGGING_CONFIG

    config: dict[str, Any] = {
        **LOGGING_CONFIG,
        "filters": {"queryless": {"()": QuerylessAccessLog}},
        "handlers": {
            name: {**handler, "filters": ["queryless"]}
            for name, handler in LOGGING_CONFIG["handlers"].items()
        },
    }
    return config
