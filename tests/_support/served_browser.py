"""The in-process ground station of the browser tests that need no simulator (tests/e2e).

``require_browser`` fails (under ``VOLIRO_REQUIRE_BROWSER=1``, as `make test` runs) or skips with
what is missing: Debian's Chromium or the built app. ``served_with_peer`` is the real ground
station (``GcsServer``: uvicorn, the built app) linked over real UDP to a PX4-like peer (a
``FakeVehicle`` or a subclass, with its options). ``solo_page`` is a tab of a Playwright and
Chromium of its own (for tests that need no module-scoped browser).
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from _support.browser_stack import CHROMIUM, FRONTEND_DIST, browser_context, refuse_missing
from _support.gcs_server import GcsServer, make_settings
from _support.ports import free_udp_port
from _support.px4_peers import FakeVehicle

LINK_TIMEOUT_S = 30.0  # the peer's link up on an idle or loaded machine


def require_browser(who: str) -> None:
    """Fail or skip ``who`` (a test's words) when Chromium or the built app is missing."""
    missing = [str(p) for p in (CHROMIUM, FRONTEND_DIST / "index.html") if not p.exists()]
    if missing:
        refuse_missing(f"{who} need(s) {', '.join(missing)} (`make chromium`, `make frontend`)")


@contextmanager
def served_with_peer(
    data_dir: Path,
    peer_type: type[FakeVehicle] = FakeVehicle,
    *,
    viser: bool = False,
    **peer_options: Any,
) -> Iterator[tuple[GcsServer, Any]]:
    """The ground station serving frontend/dist (viser's 3D scene only if ``viser``), its link
    connected to a started ``peer_type(port, **peer_options)``; both stopped on exit."""
    port = free_udp_port()
    settings = make_settings(data_dir, port, frontend_dir=FRONTEND_DIST, viser_enabled=viser)
    server = GcsServer(settings).start()
    try:
        peer = peer_type(port, **peer_options).start()
        try:
            server.wait_vehicle(peer, timeout_s=LINK_TIMEOUT_S)
            yield server, peer
        finally:
            peer.stop()
    finally:
        server.stop()


@contextmanager
def solo_page(profile_dir: Path, timeout_ms: float) -> Iterator[Any]:
    """A tab in a Chromium of its own (profile in ``profile_dir``), every UI wait and
    expectation given ``timeout_ms``."""
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=timeout_ms)
    with sync_playwright() as pw, browser_context(pw, profile_dir) as ctx:
        p = ctx.new_page()
        p.set_default_timeout(timeout_ms)
        yield p
