"""The Live page never shows a rejected value as fresh: a PX4-like peer sends good attitude,
then NaN attitude over real UDP to the real ground station (uvicorn, the built app), and
Debian's headless Chromium shows the attitude greyed and labelled stale, with the last good
numbers, and the "Rejected telemetry" line; good attitude again clears the marks."""

from __future__ import annotations

import math
import os
import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import CHROMIUM, FRONTEND_DIST, browser_context
from _support.gcs_server import GcsServer, make_settings
from _support.ports import free_udp_port
from _support.px4_peers import FakeVehicle
from journey_setup import UI_TIMEOUT_MS

pytestmark = [pytest.mark.browser, pytest.mark.slow]

NAN = math.nan
STALE_TITLE = "last good value; newer messages rejected as implausible"


@pytest.fixture
def served(tmp_path: Path) -> Iterator[tuple[GcsServer, FakeVehicle]]:
    """The ground station serving frontend/dist, and the fake vehicle it is linked to."""
    missing = [str(p) for p in (CHROMIUM, FRONTEND_DIST / "index.html") if not p.exists()]
    if missing:
        why = f"the Live stale test needs {', '.join(missing)} (`make chromium`, `make frontend`)"
        if os.environ.get("VOLIRO_REQUIRE_BROWSER") == "1":
            pytest.fail(why)
        pytest.skip(why)
    port = free_udp_port()
    server = GcsServer(make_settings(tmp_path, port, frontend_dir=FRONTEND_DIST)).start()
    peer = FakeVehicle(port).start()
    try:
        server.wait_vehicle(peer, timeout_s=30.0)
        yield server, peer
    finally:
        peer.stop()
        server.stop()


@pytest.fixture
def page(tmp_path: Path, served: tuple[GcsServer, FakeVehicle]) -> Iterator[Any]:
    from playwright.sync_api import expect, sync_playwright

    expect.set_options(timeout=UI_TIMEOUT_MS)
    with sync_playwright() as pw, browser_context(pw, tmp_path / "chromium-profile") as ctx:
        p = ctx.new_page()
        p.set_default_timeout(UI_TIMEOUT_MS)
        yield p


def test_live_nan_attitude_shown_stale_with_rejected_line_then_fresh_again(
    page: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    page.goto(f"{server.url}/?view3d=0#/live")  # no 3D view: not served here, not needed
    attitude = page.get_by_test_id("live-attitude")
    position = page.get_by_test_id("live-position")
    rejected = page.get_by_test_id("live-rejected")
    # good attitude: fresh numbers, nothing marked, no rejected line
    expect(attitude).to_have_text(re.compile(r"°"))
    expect(attitude).not_to_have_class(re.compile(r"\bstale\b"))
    expect(rejected).to_be_hidden()
    good_text = attitude.inner_text()

    # the vehicle's estimator diverges: NaN attitude (and its setpoint, same stream)
    peer.q_ned_frd = (NAN, NAN, NAN, NAN)
    expect(attitude).to_have_class(re.compile(r"\bstale\b"))
    expect(attitude).to_have_attribute("title", STALE_TITLE)
    expect(attitude).to_have_text(good_text)  # the last good value, never NaN-derived
    expect(page.get_by_test_id("live-att-err")).to_have_class(re.compile(r"\bstale\b"))
    expect(position).not_to_have_class(re.compile(r"\bstale\b"))  # its stream stays good
    expect(rejected).to_be_visible()
    expect(rejected).to_have_text(re.compile(r"^Rejected telemetry: .*ATTITUDE_QUATERNION \d+"))

    # the vehicle recovers: the marks go, the counts stay as a history
    peer.q_ned_frd = (1.0, 0.0, 0.0, 0.0)
    expect(attitude).not_to_have_class(re.compile(r"\bstale\b"))
    expect(attitude).not_to_have_attribute("title", STALE_TITLE)
    expect(rejected).to_have_text(re.compile(r"ATTITUDE_QUATERNION \d+"))
