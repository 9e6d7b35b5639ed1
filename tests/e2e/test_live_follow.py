"""The 3D view's follow toggle in Debian's headless Chromium: it moves that browser's camera
with the vehicle (read on the server: viser's copy of the browser's camera,
``ClientHandle.camera``, not pixels), and the 3D card is as tall as its content.

A module of its own: it starts its own Playwright (a context isolating the viser origin), which
cannot run beside the module-scoped browser of tests/e2e/conftest.py (sync Playwright holds a
running event loop until it is torn down).
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from _support.browser_stack import browser_context, wait_for
from _support.gcs_server import GcsServer
from _support.served_browser import require_browser, served_with_peer
from journey_setup import UI_TIMEOUT_MS
from test_live_instruments import VIEWER_WAIT_S, SetpointVehicle, _assert_card_fits
from voliro_core.mavlink import frames

pytestmark = [pytest.mark.browser, pytest.mark.slow]


@pytest.fixture
def served_3d(tmp_path: Path) -> Iterator[tuple[GcsServer, SetpointVehicle]]:
    """As ``served`` (tests/e2e/conftest.py), the peer a ``SetpointVehicle``, viser's scene on."""
    require_browser("the follow test")
    with served_with_peer(tmp_path, SetpointVehicle, viser=True) as served:
        yield served


@pytest.mark.timeout(900)  # software WebGL on a loaded machine
def test_follow_toggle_moves_this_browsers_camera_with_the_vehicle(
    tmp_path: Path, served_3d: tuple[GcsServer, SetpointVehicle]
) -> None:
    from playwright.sync_api import expect, sync_playwright

    server, peer = served_3d
    scene = server.services.scene
    assert scene is not None and scene.server is not None
    cameras = scene.cameras

    def viewer_id() -> int | None:
        ids = [c for c in scene.server.get_clients() if cameras.following(c) is not None]
        return ids[0] if ids else None

    def look_at() -> np.ndarray:
        cid = viewer_id()
        assert cid is not None
        return np.asarray(scene.server.get_clients()[cid].camera.look_at)

    def vehicle_enu() -> np.ndarray:
        return np.asarray(frames.ned_to_enu(peer.pos_ned))

    expect.set_options(timeout=UI_TIMEOUT_MS)
    with (
        sync_playwright() as pw,
        browser_context(pw, tmp_path / "profile", [scene.url()[:-1]]) as ctx,
    ):
        page = ctx.new_page()
        page.set_default_timeout(UI_TIMEOUT_MS)
        page.goto(f"{server.url}/?view3d=1#/live")
        expect(page.get_by_test_id("viser")).to_be_visible()
        wait_for(lambda: viewer_id() is not None, VIEWER_WAIT_S, "the 3D view to connect")
        _assert_card_fits(page)
        # framed on the vehicle, following it (the default)
        wait_for(
            lambda: np.allclose(look_at(), vehicle_enu(), atol=1e-3),
            VIEWER_WAIT_S,
            "the camera to look at the vehicle",
        )
        cid = viewer_id()
        assert cid is not None and cameras.following(cid) is True
        view = page.frame_locator("[data-testid=viser]")
        expect(view.get_by_text("following the vehicle")).to_be_visible(timeout=90_000)
        peer.pos_ned = (4.0, -3.0, -2.0)
        wait_for(
            lambda: np.allclose(look_at(), vehicle_enu(), atol=1e-3),
            60.0,
            "the camera to follow the vehicle",
        )
        # follow off in this browser's 3D view: the vehicle moves on, the camera stays
        view.get_by_label("Follow vehicle").click()
        wait_for(lambda: cameras.following(cid) is False, 60.0, "follow mode off")
        expect(view.get_by_text("free (not following)")).to_be_visible()
        held = look_at()
        peer.pos_ned = (6.0, 1.0, -2.5)
        wait_for(
            lambda: np.allclose(scene._h["vehicle"].position, vehicle_enu(), atol=1e-3),
            60.0,
            "the 3D view to show the vehicle moved",
        )
        np.testing.assert_allclose(look_at(), held, atol=1e-6)
        # on again: the camera comes back to the vehicle
        view.get_by_label("Follow vehicle").click()
        wait_for(
            lambda: np.allclose(look_at(), vehicle_enu(), atol=1e-3),
            60.0,
            "the camera to follow again",
        )
