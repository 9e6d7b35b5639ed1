"""Error responses: every failure is a 4xx ``{"detail": "<sentence naming the problem>"}``.

FastAPI's own request-validation errors (a list of dicts) become one readable sentence, the
link's errors get one handler per family (``LINK_ERROR_STATUS``), the body-size guard answers
413 before the body is read, and anything unexpected is logged and answered 500 with a
sentence (tests make sure no bad input reaches that path).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from voliro_gcs.link.errors import (
    CommandTimeoutError,
    LinkError,
    LinkTimeoutError,
    LogNotFoundError,
    ParamError,
    ParamUnknownError,
)

log = logging.getLogger(__name__)

JSON_BODY_LIMIT_BYTES = 64 * 1024  # commands, params: tiny JSON; anything bigger is a mistake
# A 422 body stays small whatever the input: at most this many problems listed (then one
# "and N more"), each sentence at most this long.
MAX_LISTED_PROBLEMS = 20
MAX_SENTENCE_CHARS = 300
MULTIPART_OVERHEAD_BYTES = 64 * 1024  # boundaries and part headers around an upload

# The status of each link error family (docs/api.md), and what the detail puts before the
# error's sentence. A route's error finds the handler of its most specific class.
LINK_ERROR_STATUS: dict[type[LinkError], tuple[int, str]] = {
    LinkError: (409, ""),  # no vehicle seen, link not started, a refusal the link detected
    LinkTimeoutError: (504, ""),  # no answer in time (parameter list or echo, log list)
    CommandTimeoutError: (504, "the vehicle did not answer: "),
    ParamError: (422, ""),  # the vehicle refused the value, or it cannot be encoded
    ParamUnknownError: (404, ""),
    LogNotFoundError: (404, ""),
}


def truncate(text: str, limit: int = MAX_SENTENCE_CHARS) -> str:
    """``text`` cut to ``limit`` characters, marked with an ellipsis when cut."""
    return text if len(text) <= limit else text[: limit - 1] + "\u2026"


def capped(items: list[Any], more: Callable[[int], Any]) -> list[Any]:
    """The first MAX_LISTED_PROBLEMS items, then ``more(n_left_off)`` if any were left off."""
    if len(items) <= MAX_LISTED_PROBLEMS:
        return list(items)
    return [*items[:MAX_LISTED_PROBLEMS], more(len(items) - MAX_LISTED_PROBLEMS)]


def _location(loc: tuple[Any, ...] | list[Any]) -> str:
    parts = [str(p) for p in loc if p not in ("body",)]
    return ".".join(parts) if parts else "request body"


def describe_validation_errors(errors: list[dict[str, Any]]) -> str:
    """One sentence per problem, e.g. ``altitude_m: Input should be a valid number (got 'x')``."""
    sentences = []
    for err in errors[:MAX_LISTED_PROBLEMS]:
        where = _location(err.get("loc", ()))
        msg = str(err.get("msg", "invalid"))
        if err.get("type") == "json_invalid":
            ctx = err.get("ctx") or {}
            sentences.append(f"request body is not valid JSON ({ctx.get('error', msg)})")
            continue
        if err.get("type") == "missing":
            sentences.append(f"{where}: required field is missing")
            continue
        got = err.get("input")
        shown = "" if got is None or isinstance(got, dict | list) else f" (got {got!r:.60})"
        sentences.append(truncate(f"{where}: {msg}{shown}"))
    left = len(errors) - MAX_LISTED_PROBLEMS
    more = f"; and {left} more" if left > 0 else ""
    return "; ".join(sentences) + more


def install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(_: Request, exc: RequestValidationError) -> JSONResponse:
        return JSONResponse(
            status_code=422, content={"detail": describe_validation_errors(list(exc.errors()))}
        )

    @app.exception_handler(StarletteHTTPException)
    async def _http(_: Request, exc: StarletteHTTPException) -> JSONResponse:
        return JSONResponse(
            status_code=exc.status_code,
            content={"detail": exc.detail},
            headers=getattr(exc, "headers", None),
        )

    @app.exception_handler(Exception)
    async def _unexpected(request: Request, exc: Exception) -> JSONResponse:
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return JSONResponse(
            status_code=500,
            content={"detail": f"internal error ({type(exc).__name__}); see the server log"},
        )


def install_link_error_handlers(app: FastAPI) -> None:
    """One handler per link error family: the routes let the link's errors through."""
    for family, (status, prefix) in LINK_ERROR_STATUS.items():
        app.add_exception_handler(family, _link_error_handler(status, prefix))


def _link_error_handler(
    status: int, prefix: str
) -> Callable[[Request, Exception], Awaitable[JSONResponse]]:
    async def handle(_: Request, exc: Exception) -> JSONResponse:
        return JSONResponse(status_code=status, content={"detail": f"{prefix}{exc}"})

    return handle


class BodySizeLimit:
    """ASGI middleware: 413 for bodies over the limit, by Content-Length or while streaming.

    Uploads (multipart) may carry ``upload_limit`` bytes plus framing; everything else
    ``JSON_BODY_LIMIT_BYTES``. The app's own upload handler still checks the file's size.
    """

    def __init__(self, app: ASGIApp, upload_limit: int) -> None:
        self.app = app
        self.upload_limit = upload_limit

    def _limit(self, scope: Scope) -> int:
        headers = dict(scope.get("headers") or [])
        ctype = headers.get(b"content-type", b"").decode("latin-1").lower()
        if ctype.startswith("multipart/form-data"):
            return self.upload_limit + MULTIPART_OVERHEAD_BYTES
        return JSON_BODY_LIMIT_BYTES

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http" or scope.get("method") in ("GET", "HEAD", "OPTIONS"):
            await self.app(scope, receive, send)
            return
        limit = self._limit(scope)
        headers = dict(scope.get("headers") or [])
        length = headers.get(b"content-length")
        if length is not None:
            try:
                declared = int(length)
            except ValueError:
                await _reply(send, 400, "Content-Length header is not a number")
                return
            if declared > limit:
                await _reply(send, 413, _too_large(limit))
                return
        received = 0
        started = False

        async def guarded_receive() -> Message:
            nonlocal received
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > limit:
                    raise _BodyTooLarge(limit)
            return message

        async def tracking_send(message: MutableMapping[str, Any]) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, guarded_receive, tracking_send)
        except _BodyTooLarge:
            if not started:
                await _reply(send, 413, _too_large(limit))


class _BodyTooLarge(StarletteHTTPException):
    """Raised from receive(); an HTTPException so FastAPI's body parsing passes it through."""

    def __init__(self, limit: int) -> None:
        super().__init__(status_code=413, detail=_too_large(limit))


def _too_large(limit: int) -> str:
    return f"request body is larger than the limit of {limit} bytes"


async def _reply(send: Send, status: int, detail: str) -> None:
    body = json.dumps({"detail": detail}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})
