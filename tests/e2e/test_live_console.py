"""The Live page's vehicle messages and honest status, in Debian's headless Chromium against the
real ground station (uvicorn, the built app) and a PX4-like peer over real UDP: PX4's battery
failsafe texts announced in the console with a banner until dismissed (and not again after a
reload), the flight time counted from the vehicle's arm across a page reload, the header's
vehicle values marked stale while the link is lost, and the warning for a vehicle clock at
half speed. Each test starts its own ground station and peer."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import AUTH, GcsServer
from _support.px4_peers import FakeVehicle
from _support.served_browser import require_browser, served_with_peer
from _support.waiting import wait_for
from voliro_gcs.link.dialect import make_mav

pytestmark = [pytest.mark.browser, pytest.mark.slow]

MAV_SEVERITY_EMERGENCY = 0
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_INFO = 6
# PX4's commander (battery_failsafe): mavlink_log_critical / mavlink_log_emergency
PX4_LOW = "Low battery level! Return advised"
PX4_CRITICAL_LAND = "Critical battery level!, landing"


def say(peer: FakeVehicle, severity: int, text: str) -> None:
    peer.send(make_mav(None, 1, 1).statustext_encode(severity, text.encode()))


def test_console_battery_failsafe_announced_with_banner_until_dismissed(
    tab: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    tab.goto(f"{server.url}/?view3d=0#/live")  # no 3D view: not needed here
    console = tab.get_by_test_id("msg-console")
    expect(tab.get_by_test_id("msg-empty")).to_be_visible()
    banner = tab.get_by_test_id("msg-banner")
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
    tab.get_by_test_id("msg-severity").select_option("4")  # warnings and up
    expect(rows).to_have_count(2)
    tab.get_by_test_id("msg-severity").select_option("7")
    tab.get_by_test_id("msg-search").fill("return advised")
    expect(rows).to_have_count(1)
    expect(rows.nth(0)).to_contain_text(PX4_LOW)
    tab.get_by_test_id("msg-search").fill("")

    # dismissed: gone, and not back after a reload (the history is still listed)
    tab.get_by_test_id("msg-banner-dismiss").click()
    expect(banner).to_be_hidden()
    tab.reload()
    expect(console.locator("li.msg-row")).to_have_count(3)
    expect(tab.get_by_test_id("msg-banner")).to_be_hidden()
    # a new critical message raises it again
    say(peer, MAV_SEVERITY_CRITICAL, "Battery 1 disconnected")
    expect(tab.get_by_test_id("msg-banner")).to_contain_text("Battery 1 disconnected")
    expect(tab.get_by_test_id("msg-banner")).not_to_contain_text("more")


def flight_seconds(text: str) -> int:
    m = re.search(r"flight time: (\d+):(\d\d)", text)
    assert m, text
    return int(m.group(1)) * 60 + int(m.group(2))


def test_header_flight_time_from_the_arm_survives_a_reload(
    tab: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, _ = served
    tab.goto(f"{server.url}/?view3d=0#/live")
    flight = tab.get_by_test_id("hdr-flight-time")
    expect(flight).to_have_text("flight time: —")
    with server.client() as c:
        assert c.post("/api/commands/arm", headers=AUTH).json()["accepted"]
    expect(tab.get_by_test_id("hdr-armed")).to_have_text("ARMED")
    expect(flight).to_have_text(re.compile(r"flight time: 0:0[3-9]|flight time: 0:[1-5]\d"))
    before = flight_seconds(flight.inner_text())
    tab.reload()
    # the first frame after the reload already counts from the arm, not from the page load
    expect(flight).to_have_text(re.compile(r"flight time: \d+:\d\d"))
    assert flight_seconds(flight.inner_text()) >= before
    with server.client() as c:
        assert c.post("/api/commands/disarm", headers=AUTH).json()["accepted"]
    expect(flight).to_have_text(re.compile(r"^last flight: \d+:\d\d$"))


def test_header_values_marked_stale_while_the_link_is_lost(
    tab: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    tab.goto(f"{server.url}/?view3d=0#/live")
    pills = [tab.get_by_test_id(t) for t in ("hdr-mode", "hdr-armed", "hdr-battery")]
    expect(pills[0]).to_have_text("mode: HOLD")
    for pill in pills:
        expect(pill).not_to_have_class(re.compile(r"\bstale\b"))
    peer.pause()  # the vehicle goes silent: the ground station declares the link lost
    expect(tab.get_by_test_id("link-banner")).to_contain_text("Vehicle link lost")
    for pill in pills:
        expect(pill).to_have_class(re.compile(r"\bstale\b"))
        expect(pill).to_have_attribute("title", re.compile(r"last known value.*the link is down"))
    expect(pills[0]).to_have_text("mode: HOLD")  # the last value, marked
    peer.resume()
    for pill in pills:
        expect(pill).not_to_have_class(re.compile(r"\bstale\b"))


@pytest.fixture
def slow_clock(tmp_path: Path) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    """As ``served`` (tests/e2e/conftest.py), the peer's clock at half speed."""
    require_browser("the clock warning test")
    with served_with_peer(tmp_path, clock_rate=0.5) as served:
        yield served


def test_clock_at_half_speed_warned_in_the_app(
    tab: Any, slow_clock: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, _ = slow_clock
    with server.client() as c:
        wait_for(lambda: c.get("/api/state").json()["clock"]["rate"] is not None, 60.0, "a rate")
    tab.goto(f"{server.url}/?view3d=0#/live")
    warning = tab.get_by_test_id("clock-warning")
    expect(warning).to_be_visible()
    expect(warning).to_contain_text(re.compile(r"Vehicle clock at 0\.[3-6]\d× real time"))
    expect(warning).to_contain_text("falling behind")
