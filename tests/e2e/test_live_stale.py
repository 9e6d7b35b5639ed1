"""The Live page never shows a rejected value as fresh: a PX4-like peer sends good attitude,
then NaN attitude over real UDP to the real ground station (uvicorn, the built app), and
Debian's headless Chromium shows the attitude greyed and labelled stale, with the last good
numbers, and the "Rejected telemetry" line; good attitude again clears the marks."""

from __future__ import annotations

import math
import re
from typing import Any

import pytest
from _support.gcs_server import GcsServer
from _support.px4_peers import FakeVehicle

pytestmark = [pytest.mark.browser, pytest.mark.slow]

NAN = math.nan
STALE_TITLE = "last good value; newer messages rejected as implausible"


def test_live_nan_attitude_shown_stale_with_rejected_line_then_fresh_again(
    tab: Any, served: tuple[GcsServer, FakeVehicle]
) -> None:
    from playwright.sync_api import expect

    server, peer = served
    tab.goto(f"{server.url}/?view3d=0#/live")  # no 3D view: not served here, not needed
    attitude = tab.get_by_test_id("live-attitude")
    position = tab.get_by_test_id("live-position")
    rejected = tab.get_by_test_id("live-rejected")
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
    expect(tab.get_by_test_id("live-att-err")).to_have_class(re.compile(r"\bstale\b"))
    expect(position).not_to_have_class(re.compile(r"\bstale\b"))  # its stream stays good
    expect(rejected).to_be_visible()
    expect(rejected).to_have_text(re.compile(r"^Rejected telemetry: .*ATTITUDE_QUATERNION \d+"))

    # the vehicle recovers: the marks go, the counts stay as a history
    peer.q_ned_frd = (1.0, 0.0, 0.0, 0.0)
    expect(attitude).not_to_have_class(re.compile(r"\bstale\b"))
    expect(attitude).not_to_have_attribute("title", STALE_TITLE)
    expect(rejected).to_have_text(re.compile(r"ATTITUDE_QUATERNION \d+"))
