"""The 3D view's front door: checks each request's Host and Origin, then relays it to viser.

viser (1.1.1) serves its web client and its WebSocket on one port through
``websockets.asyncio.server.serve``, with no hook to check a handshake's Origin or Host. So the
public 3D-view port is this gate: it reads one HTTP request head, answers 400 to a Host not in
the allowlist (DNS rebinding) and 403 to an Origin not allowed (a foreign page opening the
view's WebSocket), and otherwise relays the bytes both ways to viser, which listens on a free
loopback port of its own. viser answers one HTTP request per connection (it closes after any
response but a WebSocket upgrade), so every request passes the checks. Plain HTTP answers get
the security headers (frame-ancestors: only the app may embed the view).

A request without Origin is not from a browser page (browsers send it on every WebSocket
handshake); such a client could claim any Origin, so it is let through, and the view is
read-only for everyone (docs/operations.md "Security model").
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from urllib.parse import urlsplit

log = logging.getLogger(__name__)

MAX_HEAD_BYTES = 16 * 1024  # request or response head; a longer one is refused
HEAD_TIMEOUT_S = 10.0  # a client that sends no complete head in this long is dropped
RELAY_CHUNK_BYTES = 64 * 1024
CLOSE_GRACE_S = 5.0  # after one side ends, the other's remaining bytes may still flow
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")


def _bracketed(host: str) -> str:
    """A host as it appears in a Host header or URL: IPv6 literals in brackets."""
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def split_host(value: str) -> tuple[str, int | None] | None:
    """``host[:port]`` of a Host header (``[v6]:port`` too) -> (lower-case host, port), or None."""
    value = value.strip().lower()
    if value.startswith("["):
        end = value.find("]")
        if end < 0:
            return None
        host, rest = value[: end + 1], value[end + 1 :]
    else:
        host, sep, port_text = value.partition(":")
        rest = f":{port_text}" if sep else ""
    if not host:
        return None
    if not rest:
        return host, None
    if not rest.startswith(":") or not rest[1:].isdigit():
        return None
    return host, int(rest[1:])


@dataclass(frozen=True)
class HostAllowlist:
    """Host names the service answers to: exact names, or ``*.example.com`` for subdomains
    (the patterns of Starlette's TrustedHostMiddleware, which guards the API)."""

    patterns: tuple[str, ...]

    @classmethod
    def of(cls, hosts: Iterable[str]) -> HostAllowlist:
        return cls(tuple(_bracketed(h.strip().lower()) for h in hosts if h.strip()))

    def allows(self, host: str) -> bool:
        host = host.lower()
        return any(
            host == p or (p.startswith("*.") and host.endswith(p[1:])) or p == "*"
            for p in self.patterns
        )


@dataclass(frozen=True)
class OriginPolicy:
    """Which browser origins may use the view: an allowed host on one of ``ports`` (the view's
    own, whose page opens the WebSocket, and the app's), over http(s), or one of ``extra``
    (exact ``scheme://host:port``)."""

    hosts: HostAllowlist
    ports: frozenset[int]
    extra: frozenset[str] = frozenset()

    def allows(self, origin: str) -> bool:
        origin = origin.strip().lower().rstrip("/")
        if origin in self.extra:
            return True
        try:
            url = urlsplit(origin)
            port = url.port or {"http": 80, "https": 443}.get(url.scheme)
        except ValueError:
            return False
        if url.scheme not in ("http", "https") or url.hostname is None:
            return False
        return self.hosts.allows(_bracketed(url.hostname)) and port in self.ports


@dataclass(frozen=True)
class _Head:
    raw: bytes
    headers: dict[str, str]  # lower-case names; a repeated header keeps its first value


def _parse_head(raw: bytes) -> _Head | None:
    lines = raw.decode("latin-1").split("\r\n")
    if len(lines[0].split(" ")) < 3:
        return None
    headers: dict[str, str] = {}
    for line in lines[1:]:
        if not line:
            continue
        name, sep, value = line.partition(":")
        if not sep or not name or name != name.strip():
            return None
        headers.setdefault(name.lower(), value.strip())
    return _Head(raw, headers)


def _refusal(status: str, reason: str) -> bytes:
    body = reason.encode()
    return (
        f"HTTP/1.1 {status}\r\nContent-Type: text/plain; charset=utf-8\r\n"
        f"Content-Length: {len(body)}\r\nConnection: close\r\n\r\n"
    ).encode() + body


class ViewGate:
    """Listens on ``host:port`` and relays checked requests to viser on 127.0.0.1:``upstream_port``.

    ``access`` says which Host names (others get 400) and browser origins (others get 403)
    are accepted; viser's plain HTTP answers get the security headers (CSP frame-ancestors).
    """

    def __init__(self, host: str, port: int, upstream_port: int, access: ViewAccess) -> None:
        self.host = host
        self.requested_port = port
        self.upstream_port = upstream_port
        self.access = access
        self.hosts = HostAllowlist.of(access.hosts)
        self.origins = access.origin_policy(port)  # the bound port's, once started
        headers = {
            "Content-Security-Policy": f"frame-ancestors {access.frame_ancestors()}",
            "X-Content-Type-Options": "nosniff",
            "Referrer-Policy": "no-referrer",
        }
        self.extra_headers = "".join(f"{k}: {v}\r\n" for k, v in headers.items()).encode()
        self.refused = 0  # requests refused (bad Host, Origin or head), for tests and logs
        self.viewers = 0  # WebSocket connections relayed now: the browsers showing the view
        self.on_viewer: Callable[[], None] | None = None  # called when one connects
        self._sock: socket.socket | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._stopped: asyncio.Event | None = None

    @property
    def port(self) -> int:
        if self._sock is None:
            raise RuntimeError("view gate not started")
        return int(self._sock.getsockname()[1])

    def start(self) -> None:
        """Bind now (a port in use is an OSError here, not later), then serve in a thread."""
        family = socket.AF_INET6 if ":" in self.host else socket.AF_INET
        self._sock = socket.create_server((self.host, self.requested_port), family=family)
        self.origins = self.access.origin_policy(self.port)
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self._serve, args=(ready,), name="viser-gate", daemon=True
        )
        self._thread.start()
        ready.wait()

    def stop(self) -> None:
        if self._loop is not None and self._stopped is not None:
            self._loop.call_soon_threadsafe(self._stopped.set)
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self._sock is not None:
            self._sock.close()
            self._sock = None

    def _serve(self, ready: threading.Event) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop

        async def main() -> None:
            self._stopped = asyncio.Event()
            server = await asyncio.start_server(self._handle, sock=self._sock, limit=MAX_HEAD_BYTES)
            ready.set()
            async with server:
                await self._stopped.wait()
            # the open connections' handlers end with the gate (Python 3.11's server does not)
            others = [t for t in asyncio.all_tasks() if t is not asyncio.current_task()]
            for task in others:
                task.cancel()
            await asyncio.gather(*others, return_exceptions=True)

        try:
            loop.run_until_complete(main())
        finally:
            ready.set()
            loop.close()

    # ------------------------------------------------------------------ one connection
    async def _handle(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        upstream: asyncio.StreamWriter | None = None
        viewer = False
        try:
            try:
                raw = await asyncio.wait_for(reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
            except (asyncio.IncompleteReadError, TimeoutError, ConnectionError):
                return
            except asyncio.LimitOverrunError:
                writer.write(_refusal("431 Request Header Fields Too Large", "head too long"))
                self.refused += 1
                return
            head = _parse_head(raw)
            refusal = self._check(head)
            if refusal is not None:
                self.refused += 1
                writer.write(refusal)
                await writer.drain()
                return
            assert head is not None
            up_reader, upstream = await asyncio.open_connection(
                "127.0.0.1", self.upstream_port, limit=MAX_HEAD_BYTES
            )
            upstream.write(head.raw)
            if head.headers.get("upgrade", "").lower() != "websocket":
                response = await asyncio.wait_for(up_reader.readuntil(b"\r\n\r\n"), HEAD_TIMEOUT_S)
                writer.write(response[:-2] + self.extra_headers + b"\r\n")
            else:
                viewer = True
                self.viewers += 1
                if self.on_viewer is not None:
                    self.on_viewer()
            await _relay(reader, writer, up_reader, upstream)
        except (ConnectionError, TimeoutError, asyncio.IncompleteReadError, OSError) as exc:
            log.debug("3D view connection ended: %s", exc)
        except asyncio.LimitOverrunError:
            log.warning("viser sent a response head over %d bytes", MAX_HEAD_BYTES)
        finally:
            if viewer:
                self.viewers -= 1
            for w in (writer, upstream):
                if w is not None:
                    w.close()
                    with contextlib.suppress(ConnectionError, OSError):
                        await w.wait_closed()

    def _check(self, head: _Head | None) -> bytes | None:
        if head is None:
            return _refusal("400 Bad Request", "malformed request")
        host = split_host(head.headers.get("host", ""))
        if host is None or not self.hosts.allows(host[0]):
            log.warning("3D view: refused Host %r", head.headers.get("host"))
            return _refusal("400 Bad Request", "Invalid host header")
        origin = head.headers.get("origin")
        if origin is not None and not self.origins.allows(origin):
            log.warning("3D view: refused Origin %r", origin)
            return _refusal("403 Forbidden", f"origin {origin} is not allowed")
        return None


async def _pipe(src: asyncio.StreamReader, dst: asyncio.StreamWriter) -> None:
    with contextlib.suppress(ConnectionError, OSError):
        while data := await src.read(RELAY_CHUNK_BYTES):
            dst.write(data)
            await dst.drain()
        if dst.can_write_eof():
            dst.write_eof()


async def _relay(
    a_reader: asyncio.StreamReader,
    a_writer: asyncio.StreamWriter,
    b_reader: asyncio.StreamReader,
    b_writer: asyncio.StreamWriter,
) -> None:
    """Bytes both ways until both sides end (the later one gets CLOSE_GRACE_S)."""
    tasks = {
        asyncio.create_task(_pipe(a_reader, b_writer)),
        asyncio.create_task(_pipe(b_reader, a_writer)),
    }
    _done, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    if pending:
        _done, pending = await asyncio.wait(pending, timeout=CLOSE_GRACE_S)
    for task in pending:
        task.cancel()
    await asyncio.gather(*pending, return_exceptions=True)


@dataclass(frozen=True)
class ViewAccess:
    """Who may use the 3D view: Host names (exact or ``*.domain``), the app's port (its
    pages embed the view; None = not known, as with port 0) and extra exact origins."""

    hosts: tuple[str, ...] = LOOPBACK_HOSTS
    app_port: int | None = None
    extra_origins: tuple[str, ...] = ()

    def origin_policy(self, view_port: int) -> OriginPolicy:
        ports = {view_port} | ({self.app_port} if self.app_port else set())
        extra = frozenset(o.strip().lower().rstrip("/") for o in self.extra_origins)
        return OriginPolicy(HostAllowlist.of(self.hosts), frozenset(ports), extra)

    def frame_ancestors(self) -> str:
        """CSP sources of the pages that may embed the view: the app on the allowed hosts."""
        if "*" in self.hosts:
            return "*"
        port = str(self.app_port) if self.app_port else "*"
        # CSP sources cannot name IPv6 literals: an app opened at http://[::1]:... cannot
        # embed the view (docs/operations.md); every other allowed host can
        sources = [f"{h.lower()}:{port}" for h in self.hosts if ":" not in h]
        return " ".join([*sources, *self.extra_origins])
