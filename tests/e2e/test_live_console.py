"""The Live page's vehicle messages and honest status, in Debian's headless Chromium against the
real ground station (uvicorn, the built app) and a PX4-like peer over real UDP: PX4's battery
failsafe texts announced in the console with a banner until dismissed (and not again after a
reload), the flight time counted from the vehicle's arm across a page reload, the header's
vehicle values marked stale while the link is lost, and the warning for a vehicle clock at
half speed. Each test starts its own ground station and peer."""

from __future__ import annotations

import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import CHROMIUM, FRONTEND_DIST, browser_context
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from journey_setup import UI_TIMEOUT_MS
from voliro_gcs.link.dialect import make_mav

pytestmark = [pytest.mark.browser, pytest.mark.slow]

MAV_SEVERITY_EMERGENCY = 0
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_INFO = 6
# PX4's commander (battery_failsafe): mavlink_log_critical / mavlink_log_emergency
PX4_LOW = "Low battery level! Return advised"
PX4_CRITICAL_LAND = "Critical battery level!, landing"


def _served(tmp_path: Path, **peer_options: Any) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    missing = [str(p) for p in (CHROMIUM, FRONTEND_DIST / "index.html") if not p.exists()]
    if missing:
        why = f"the console tests need {', '.join(missing)} (`make chromium`, `make frontend`)"
        if os.environ.get("VOLIRO_REQUIRE_BROWSER") == "1":
            pytest.fail(why)
        pytest.skip(why)
    port = free_udp_port()
    server = GcsServer(make_settings(tmp_path, port, frontend_dir=FRONTEND_DIST)).start()
    peer = FakeVehicle(port, **peer_options).start()
    try:
        server.wait_vehicle(peer, timeout_s=30.0)
        yield server, peer
    finally:
        peer.stop()
        server.stop()


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    yield from _served(tmp_path)


@pytest.fixture
def page(tmp_path: Path) -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)
    with sync_playwright() as pw, browser_context(pw, tmp_path / "chromium-profile") as ctx:
        p = ctx.new_page()
        p.set_default_timeout(UI_TIMEOUT_MS)
        yield p


def say(peer: FakeVehicle, severity: int, text: str) -> None:
    peer.send(make_mav(None, 1, 1).statustext_encode(severity, text.encode()))


def test_console_battery_failsafe_announced_with_banner_until_dismissed(
    page: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    page.goto(f"{server.url}/?view3d=0#/live")  # no 3D view: not needed here
    console = page.get_by_test_id("msg-console")
    expect(page.get_by_test_id("msg-empty")).to_be_visible()
    banner = page.get_by_test_id("msg-banner")
    expect(banner).to_be_hidden()

    say(peer, MAV_SEVERITY_CRITICAL, PX4_LOW)
    say(peer, MAV_SEVERITY_EMERGENCY, PX4_CRITICAL_LAND)
    say(peer, MAV_SEVERITY_INFO, "Landing detected")
    rows = console.locator("li.msg-row")
    expect(rows).to_have_count(3)
    expect(rows.nth(0)).to_contain_text("Landing detected")  # newest first
    expect(rows.nth(1)).to_contain_text(PX4_CRITICAL_LAND)
    expect(rows.nth(1)).to_have_class(re.compile(r"\bsev-emergency\b"))
    expect(rows.nth(1).locator(".msg-sev")).to_have_text("emergency")
    expect(rows.nth(1).locator("time")).to_have_text(re.compile(r"^\d\d:\d\d:\d\d$"))
    expect(rows.nth(0)).to_have_class(re.compile(r"\bsev-info\b"))
    # the banner: the newest critical-and-above, and how many more
    expect(banner).to_be_visible()
    expect(banner).to_contain_text("EMERGENCY")
    expect(banner).to_contain_text(f"{PX4_CRITICAL_LAND} (+1 more)")

    # filters: severity and text
    page.get_by_test_id("msg-severity").select_option("4")  # warnings and up
    expect(rows).to_have_count(2)
    page.get_by_test_id("msg-severity").select_option("7")
    page.get_by_test_id("msg-search").fill("return advised")
    expect(rows).to_have_count(1)
    expect(rows.nth(0)).to_contain_text(PX4_LOW)
    page.get_by_test_id("msg-search").fill("")

    # dismissed: gone, and not back after a reload (the history is still listed)
    page.get_by_test_id("msg-banner-dismiss").click()
    expect(banner).to_be_hidden()
    page.reload()
    expect(console.locator("li.msg-row")).to_have_count(3)
    expect(page.get_by_test_id("msg-banner")).to_be_hidden()
    # a new critical message raises it again
    say(peer, MAV_SEVERITY_CRITICAL, "Battery 1 disconnected")
    expect(page.get_by_test_id("msg-banner")).to_contain_text("Battery 1 disconnected")
    expect(page.get_by_test_id("msg-banner")).not_to_contain_text("more")


def flight_seconds(text: str) -> int:
    m = re.search(r"flight time: (\d+):(\d\d)", text)
    assert m, text
    return int(m.group(1)) * 60 + int(m.group(2))


def test_header_flight_time_from_the_arm_survives_a_reload(
    page: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, _ = served
    page.goto(f"{server.url}/?view3d=0#/live")
    flight = page.get_by_test_id("hdr-flight-time")
    expect(flight).to_have_text("flight time: —")
    with server.client() as c:
        assert c.post("/api/commands/arm", headers=AUTH).json()["accepted"]
    expect(page.get_by_test_id("hdr-armed")).to_have_text("ARMED")
    expect(flight).to_have_text(re.compile(r"flight time: 0:0[3-9]|flight time: 0:[1-5]\d"))
    before = flight_seconds(flight.inner_text())
    page.reload()
    # the first frame after the reload already counts from the arm, not from the page load
    expect(flight).to_have_text(re.compile(r"flight time: \d+:\d\d"))
    assert flight_seconds(flight.inner_text()) >= before
    with server.client() as c:
        assert c.post("/api/commands/disarm", headers=AUTH).json()["accepted"]
    expect(flight).to_have_text(re.compile(r"^last flight: \d+:\d\d$"))


def test_header_values_marked_stale_while_the_link_is_lost(
    page: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    page.goto(f"{server.url}/?view3d=0#/live")
    pills = [page.get_by_test_id(t) for t in ("hdr-mode", "hdr-armed", "hdr-battery")]
    expect(pills[0]).to_have_text("mode: HOLD")
    for pill in pills:
        expect(pill).not_to_have_class(re.compile(r"\bstale\b"))
    peer.pause()  # the vehicle goes silent: the ground station declares the link lost
    expect(page.get_by_test_id("link-banner")).to_contain_text("Vehicle link lost")
    for pill in pills:
        expect(pill).to_have_class(re.compile(r"\bstale\b"))
        expect(pill).to_have_attribute("title", re.compile(r"last known value.*the link is down"))
    expect(pills[0]).to_have_text("mode: HOLD")  # the last value, marked
    peer.resume()
    for pill in pills:
        expect(pill).not_to_have_class(re.compile(r"\bstale\b"))


@pytest.fixture
def slow_clock(tmp_path: Path) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    yield from _served(tmp_path, clock_rate=0.5)


def test_clock_at_half_speed_warned_in_the_app(
    page: Any, slow_clock: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, _ = slow_clock
    with server.client() as c:
        wait_for(lambda: c.get("/api/state").json()["clock"]["rate"] is not None, 60.0, "a rate")
    page.goto(f"{server.url}/?view3d=0#/live")
    warning = page.get_by_test_id("clock-warning")
    expect(warning).to_be_visible()
    expect(warning).to_contain_text(re.compile(r"Vehicle clock at 0\.[3-6]\d× real time"))
    expect(warning).to_contain_text("falling behind")
