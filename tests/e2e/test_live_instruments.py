"""The Live page's instruments in Debian's headless Chromium: the attitude indicator's numbers,
the local map (a PX4-like peer without GPS: hidden with the reason; the real simulator with its
simulated GNSS: home, vehicle and track), the 3D card as tall as its content, and the 3D view's
follow toggle in test_live_follow.py (its own module: it starts its own Playwright, which cannot
run beside this module's module-scoped browser).

These tests open ``?view3d=0``: the (slow, software-rendered) 3D view is not loaded.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import Stack, wait_for
from _support.gcs_server import GcsServer
from _support.px4_peers import FakeVehicle
from _support.served_browser import require_browser, served_with_peer
from voliro_core.mavlink import frames
from voliro_core.so3 import quat_from_euler_zyx

pytestmark = [pytest.mark.browser, pytest.mark.slow]

VIEWER_WAIT_S = 90.0  # software WebGL: viser's client may take a while to connect
LAYOUT_WAIT_MS = 120_000
CARD_PADDING_MAX_PX = 20  # the card's own padding and border (0.8 rem at 14 px = 11.2 px)


class SetpointVehicle(FakeVehicle):
    """The PX4-like peer, its ATTITUDE_TARGET carrying ``sp_q_ned_frd`` instead of its attitude."""

    sp_q_ned_frd: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def send(self, msg: Any) -> None:
        if msg.get_type() == "ATTITUDE_TARGET":
            msg.q = list(self.sp_q_ned_frd)
        super().send(msg)


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[GcsServer, SetpointVehicle]]:
    """As ``served`` (tests/e2e/conftest.py), the peer a ``SetpointVehicle``."""
    require_browser("the instrument tests")
    with served_with_peer(tmp_path, SetpointVehicle) as served:
        yield served


def _assert_card_fits(page: Any) -> None:
    """The 3D card ends right below its last child: no empty band."""
    # generous waits: software WebGL in the iframe can starve the page for a while
    card = page.get_by_test_id("viewer-card").bounding_box(timeout=LAYOUT_WAIT_MS)
    toggle = page.get_by_test_id("view3d-toggle").bounding_box(timeout=LAYOUT_WAIT_MS)
    assert card is not None and toggle is not None
    band = card["y"] + card["height"] - (toggle["y"] + toggle["height"])
    assert 0 <= band <= CARD_PADDING_MAX_PX, f"{band:.0f} px below the toggle"


def _q_ned(roll_deg: float, pitch_deg: float, yaw_deg: float) -> tuple[float, float, float, float]:
    w, x, y, z = quat_from_euler_zyx(
        math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg)
    )
    return float(w), float(x), float(y), float(z)


def test_hud_shows_vehicle_attitude_and_setpoint_numbers_map_hidden_without_gps(
    tab: Any, served: tuple[GcsServer, SetpointVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    # MAVLink ATTITUDE's angles (NED/FRD), what a pilot's instrument reads
    peer.q_ned_frd = _q_ned(12.0, -7.5, 250.0)
    peer.sp_q_ned_frd = _q_ned(0.0, 3.0, 270.0)
    tab.goto(f"{server.url}/?view3d=0#/live")
    expect(tab.get_by_test_id("hud-roll")).to_have_text("12.0 °")
    expect(tab.get_by_test_id("hud-pitch")).to_have_text("-7.5 °")
    expect(tab.get_by_test_id("hud-heading")).to_have_text("250.0 °")
    expect(tab.get_by_test_id("hud-sp-roll")).to_have_text("0.0 °")
    expect(tab.get_by_test_id("hud-sp-pitch")).to_have_text("3.0 °")
    expect(tab.get_by_test_id("hud-sp-heading")).to_have_text("270.0 °")
    hud = tab.get_by_role("img", name=re.compile(r"^Attitude indicator: roll 12\.0 °"))
    expect(hud).to_be_visible()
    expect(hud).to_have_attribute("aria-label", re.compile(r"setpoint roll 0\.0 °, pitch 3\.0 °"))
    # the peer reports no global position: no map, and why
    expect(tab.get_by_test_id("map-none")).to_contain_text("no global position")
    expect(tab.get_by_test_id("map")).to_be_hidden()
    # 3D view hidden: its card collapses to the note and the toggle
    _assert_card_fits(tab)
    card = tab.get_by_test_id("viewer-card").bounding_box(timeout=LAYOUT_WAIT_MS)
    assert card is not None and card["height"] < 140


@pytest.mark.timeout(900)  # the simulator stack's start on a loaded machine
def test_map_shows_simulated_gnss_position_east_north_of_home(
    stack: Stack, on_ground: None, browser: Any
) -> None:
    from playwright.sync_api import expect

    def located() -> bool:
        gp = stack.state()["global_position"]
        return gp is not None and gp["east_m"] is not None

    wait_for(located, 60.0, "the simulator's GNSS position and home", stack)
    gp = stack.state()["global_position"]
    # the simulator's GNSS is around its home: the API's east/north is the local position
    n, e, _ = frames.global_to_local_ned(
        gp["lat_deg"], gp["lon_deg"], gp["alt_amsl_m"],
        gp["home_lat_deg"], gp["home_lon_deg"], gp["home_alt_amsl_m"],
    )  # fmt: skip
    assert (gp["east_m"], gp["north_m"]) == pytest.approx((e, n), abs=1e-6)
    page = browser.new_page()
    try:
        page.goto(f"{stack.api_url}/?view3d=0#/live")
        expect(page.get_by_test_id("map")).to_be_visible()
        expect(page.get_by_test_id("map-none")).to_be_hidden()
        expect(page.get_by_test_id("map-position")).to_have_text(
            re.compile(r"^-?\d+\.\d m E, -?\d+\.\d m N$")
        )
        text = page.get_by_test_id("map-position").text_content()
        east, north = (float(v) for v in re.findall(r"-?\d+\.\d", text))
        now = stack.state()["global_position"]
        assert (east, north) == pytest.approx((now["east_m"], now["north_m"]), abs=0.2)
        label = page.get_by_test_id("map").get_attribute("aria-label")
        assert re.search(r"m east, .* m north of home, .* scale bar \d+ (m|cm)", label), label
        expect(page.get_by_test_id("map-global")).to_contain_text(f"{gp['lat_deg']:.4f}")
    finally:
        page.close()
