"""The whole user journey in Debian's headless Chromium against the real simulator and ground
station: watch Live, be refused without a token, upload an invalid and a valid trajectory,
fly it, find the flight, read its report, download and check its MCAP, see the link-lost banner.

The tests run in file order, like a person working through the app, and share one vehicle; but
each opens its own page and asks for the vehicle state it starts from (conftest's fixtures
set it up through the API when an earlier test did not leave it so), and asserts on what the
page shows. Waits for real work (a flight, a report's plots and maps) are generous.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import Stack, shot, wait_for
from journey_setup import (
    FLY_TIMEOUT_S,
    LAND_TIMEOUT_S,
    SUMMARY_TIMEOUT_S,
    VALID_NAME,
    open_app,
    valid_csv,
)

pytestmark = [pytest.mark.browser, pytest.mark.slow]

LOG_TIMEOUT_S = 180.0
REPORT_TIMEOUT_MS = 120_000  # a report's plots and maps: ~10 s for a 10-minute flight, idle


def _expect() -> Any:
    from playwright.sync_api import expect

    return expect


def _confirm(page: Any) -> None:
    page.get_by_test_id("confirm-ok").click()


INVALID_CSV = (
    "\n".join(
        [
            "t,x,y,z,qw,qx,qy,qz",
            "0,0,0,1.5,1,0,0,0",
            "1,0,0,1.5,1.3,0,0,0",  # sample 1: quaternion norm 1.3
            "0.5,0,0,1.5,1,0,0,0",  # sample 2: time goes back
            "2,50,0,1.5,1,0,0,0",  # sample 3: 50 m in 1.5 s, over every speed limit / geofence
        ]
    )
    + "\n"
)


def test_live_page_telemetry_updates_and_vehicle_shown(page: Any, stack: Stack) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=False, view3d=True)
    expect(page.get_by_test_id("hdr-link")).to_have_text(re.compile("connected"))
    t1 = page.get_by_test_id("live-time").inner_text()
    expect(page.get_by_test_id("live-time")).not_to_have_text(t1)  # vehicle time advances
    expect(page.get_by_test_id("live-position")).to_have_text(
        re.compile(r"-?\d+\.\d+, -?\d+\.\d+, -?\d+\.\d+")
    )
    expect(page.get_by_test_id("viser")).to_have_attribute(
        "src", re.compile(rf":{stack.viser_port}")
    )
    expect(page.locator("[data-testid=link-banner]")).to_be_hidden()
    expect(page.get_by_test_id("token-status")).to_have_text(re.compile("Read-only"))
    # viser renders WebGL in software here (no GPU) and starves the page and the real-time
    # simulator; the other tests open the app without it (the Live screenshot shows it)
    page.get_by_test_id("view3d-toggle").click()
    expect(page.get_by_test_id("view3d-toggle")).to_have_attribute("aria-pressed", "false")
    expect(page.get_by_test_id("viser")).to_have_count(0)


def test_control_without_token_refused_in_words(page: Any, stack: Stack) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=False)
    page.get_by_test_id("cmd-arm").click()
    _confirm(page)
    expect(page.get_by_test_id("cmd-msg")).to_have_text(re.compile("needs the control token"))
    shot(page, "live-read-only")


def test_wrong_token_rejected_then_right_token_enables_control(page: Any, stack: Stack) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=False)
    expect(page.get_by_test_id("token-status")).to_have_text(re.compile("Read-only"))
    page.fill("#token", "not-the-token")
    page.keyboard.press("Enter")
    expect(page.get_by_test_id("token-status")).to_have_text(re.compile("rejected"))
    page.fill("#token", stack.token)
    page.get_by_role("button", name="Use token").click()
    expect(page.get_by_test_id("token-status")).to_have_text("Control enabled")


def test_parameter_editor_validates_and_reports_refusal(page: Any, stack: Stack) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=True)
    page.fill("#param-filter", "VX_KP")
    row = page.locator("tr[data-param='VX_KP']")
    box = row.locator("input")
    original = box.input_value()  # the value at its float32 precision
    result = row.locator(".param-msg")
    box.fill("abc")
    box.press("Enter")
    expect(result).to_have_text(re.compile("is not a number"))  # caught before sending
    box.fill("-5")
    row.get_by_role("button", name="Set").click()
    # the vehicle's own reason, once and as it sent it (two STATUSTEXT chunks joined)
    expect(result).to_have_text("param VX_KP refused: VX_KP = -5 is out of range [0, 1000]")
    box.fill(original)
    row.get_by_role("button", name="Set").click()
    expect(result).to_have_text(re.compile("set to"))


def test_live_takeoff_vehicle_moves(page: Any, stack: Stack, on_ground: None) -> None:
    expect = _expect()
    open_app(page, stack, "live", token=True)
    expect(page.get_by_test_id("token-status")).to_have_text("Control enabled")
    page.get_by_test_id("cmd-arm").click()
    _confirm(page)
    expect(page.get_by_test_id("cmd-msg")).to_have_text(re.compile("Arm: accepted"))
    page.get_by_test_id("cmd-takeoff").click()
    _confirm(page)
    expect(page.get_by_test_id("cmd-msg")).to_have_text(re.compile("Take off: accepted"))
    expect(page.get_by_test_id("hdr-armed")).to_have_text("ARMED")
    expect(page.get_by_test_id("hdr-recording")).to_be_visible()  # recorded from arming

    # the vehicle climbs: the position shown on the page passes 1 m altitude
    def airborne() -> bool:
        z = float(page.get_by_test_id("live-position").inner_text().split(",")[2])
        return z > 1.0

    wait_for(airborne, 60, "the Live page to show the vehicle above 1 m", stack)
    wait_for(
        lambda: stack.state()["mode"] not in ("TAKEOFF", None), 60, "take-off to finish", stack
    )
    expect(page.locator(".bar-value").first).to_have_text(re.compile(r"\d+\.\d W"))
    expect(page.get_by_test_id("live-eta-p")).to_have_text(re.compile(r"\d\.\d{3}"))
    assert int(page.locator("figure.plot").first.get_attribute("data-points") or 0) > 10
    shot_with_3d_view(page, "live")


def shot_with_3d_view(page: Any, name: str) -> None:
    """Screenshot of Live with the viser view, in a tab of its own that is closed afterwards:
    without a GPU its software WebGL can stall every tab of the same site."""
    view = page.context.new_page()
    try:
        view.goto(page.url.split("#")[0].split("?")[0] + "?view3d=1#/live")
        _expect()(view.get_by_test_id("viser")).to_be_visible()
        _expect()(view.get_by_test_id("hdr-armed")).to_have_text("ARMED")
        view.wait_for_timeout(4000)  # let viser connect and draw the vehicle
        # the viewport only: a full-page shot re-renders viser's canvas in software
        shot(view, name, full_page=False, timeout_ms=90_000)
    finally:
        view.close()


def test_invalid_trajectory_lists_issues_by_kind_then_per_sample(page: Any, stack: Stack) -> None:
    expect = _expect()
    open_app(page, stack, "trajectories", token=True)
    # dropped on the drop zone, as a person drags a file from the desktop
    dt = page.evaluate_handle(
        """([name, text]) => {
            const dt = new DataTransfer();
            dt.items.add(new File([text], name, {type: "text/csv"}));
            return dt;
        }""",
        ["e2e_bad.csv", INVALID_CSV],
    )
    page.dispatch_event("[data-testid=dropzone]", "drop", {"dataTransfer": dt})
    result = page.get_by_test_id("upload-result")
    expect(result).to_have_text(re.compile("e2e_bad.csv was rejected"))
    # one heading per kind of problem with its count; opened, its lines name the samples
    kinds = page.get_by_test_id("issues").locator("li.issue-kind")
    expect(kinds.first).to_be_visible()
    for heading in page.get_by_test_id("issue-kind").all_inner_texts():
        assert re.search(r" × \d+", heading), heading
    for details in page.get_by_test_id("issues").locator("details").all():
        if details.get_attribute("open") is None:
            details.locator("summary").click()
    lines = page.get_by_test_id("issue-line")
    expect(lines.first).to_have_text(re.compile(r"^(Sample \d+|File)"))
    texts = lines.all_inner_texts()
    assert any(t.startswith("Sample 1") for t in texts), texts
    assert any("limit:" in t for t in texts), texts
    shot(page, "trajectories-invalid")


def test_builtin_trajectory_aborted_vehicle_holds(page: Any, stack: Stack, hovering: None) -> None:
    expect = _expect()
    open_app(page, stack, "trajectories", token=True)
    row = page.locator("tr[data-traj='hover']")
    expect(row).to_contain_text("built-in")
    row.get_by_role("button", name="Fly").click()
    _confirm(page)
    expect(page.get_by_test_id("exec-state")).to_have_text(
        re.compile("running: hover"), timeout=30_000
    )
    page.get_by_test_id("exec-abort").click()
    expect(page.get_by_test_id("exec-state")).to_have_text(re.compile("aborted"))
    wait_for(lambda: stack.state()["mode"] == "HOLD", 30, "the vehicle to hold after abort", stack)


def test_valid_trajectory_previewed_flown_with_progress(
    page: Any, stack: Stack, tmp_path: Path, hovering: None, no_uploaded_valid: None
) -> None:
    expect = _expect()
    open_app(page, stack, "trajectories", token=True)
    good = tmp_path / f"{VALID_NAME}.csv"
    good.write_text(valid_csv())
    # keyboard only: the file button takes focus and opens the file picker with Enter
    choose = page.get_by_test_id("choose-file")
    choose.focus()
    expect(choose).to_be_focused()
    page.evaluate(
        """() => {
            window.__pickerOpened = false;
            document.getElementById("traj-file").addEventListener(
                "click", () => { window.__pickerOpened = true; }, {once: true});
        }"""
    )
    page.keyboard.press("Enter")
    page.wait_for_function("() => window.__pickerOpened === true", timeout=10_000)
    # the file goes into the input the picker fills: Playwright's filechooser event is
    # racy in headless Chromium (it timed out in CI; microsoft/playwright#28023)
    page.set_input_files("#traj-file", str(good))
    expect(page.get_by_test_id("upload-result")).to_have_text(re.compile("is valid"))
    expect(page.get_by_test_id("preview").locator("figure.plot").first).to_have_attribute(
        "data-points", re.compile(r"[1-9]\d*")
    )
    # with a token the preview also draws the planned path in the 3D view
    expect(page.get_by_test_id("preview-3d")).to_have_text(re.compile("drawn in the 3D view"))
    row = page.locator("tr[data-traj]", has_text=VALID_NAME)
    row.get_by_role("button", name="Fly").click()
    _confirm(page)
    expect(page.get_by_test_id("exec-state")).to_have_text(re.compile("running"), timeout=30_000)
    progress = page.get_by_test_id("exec-progress")
    wait_for(
        lambda: float(progress.evaluate("p => p.value")) > 0.2, 60, "progress past 20 %", stack
    )
    shot(page, "trajectories-flying")
    expect(page.get_by_test_id("exec-state")).to_have_text(
        re.compile("done"), timeout=FLY_TIMEOUT_S * 1000
    )
    assert float(progress.evaluate("p => p.value")) == pytest.approx(1.0)


def test_flight_listed_after_landing(page: Any, stack: Stack, flown_in_air: str) -> None:
    expect = _expect()
    flight_id = flown_in_air
    open_app(page, stack, "live", token=True)
    page.get_by_test_id("cmd-land").click()
    _confirm(page)
    expect(page.get_by_test_id("cmd-msg")).to_have_text(re.compile("Land: accepted"))
    wait_for(lambda: stack.state()["landed"] is True, LAND_TIMEOUT_S, "the vehicle to land", stack)
    if stack.state()["armed"]:
        page.get_by_test_id("cmd-disarm").click()
        _confirm(page)
    wait_for(lambda: not stack.state()["armed"], 30, "the vehicle to disarm", stack)
    page.goto(page.url.split("#")[0] + "#/flights")
    row = page.locator(f"tr[data-flight='{flight_id}']")
    wait_for(
        lambda: "complete" in row.inner_text() or "recovered" in row.inner_text(),
        SUMMARY_TIMEOUT_S,  # turns complete once its summary is computed (a worker process)
        "the flight to be complete",
        stack,
    )
    page.reload()
    # the catalog names the trajectory flown last in the flight (a hover may precede it)
    expect(page.locator(f"tr[data-flight='{flight_id}']")).to_contain_text(VALID_NAME)


def test_onboard_log_downloaded_with_progress(
    page: Any, stack: Stack, tmp_path: Path, complete_flight: str, on_ground: None
) -> None:
    from pyulog import ULog

    expect = _expect()
    open_app(page, stack, "flights", token=True)  # the vehicle has logged the flight
    page.get_by_role("button", name="List onboard logs").click()
    rows = page.get_by_test_id("onboard-logs").locator("tr")
    expect(rows.first).to_be_visible(timeout=60_000)
    last = rows.last
    last.get_by_role("button", name="Download").click()
    link = last.get_by_role("link", name="save .ulg")
    expect(link).to_be_visible(timeout=LOG_TIMEOUT_S * 1000)
    size = float(last.locator("progress").evaluate("p => p.max"))
    assert float(last.locator("progress").evaluate("p => p.value")) == size
    shot(page, "flights")
    with page.expect_download() as dl:
        link.click()
    path = tmp_path / "onboard.ulg"
    dl.value.save_as(str(path))
    ulog = ULog(str(path))
    assert ulog.data_list, "the downloaded ULog has no logged topics"


def test_report_plots_and_maps_drawn(page: Any, stack: Stack, complete_flight: str) -> None:
    expect = _expect()
    open_app(page, stack, "flights", token=False)
    row = page.locator(f"tr[data-flight='{complete_flight}']")
    row.get_by_role("link", name="Report").click()
    # the report is real work (the analysis process reads the whole recording): generous
    plots = page.get_by_test_id("report-plots").locator("figure.plot")
    expect(plots).to_have_count(7, timeout=REPORT_TIMEOUT_MS)
    for i in range(7):
        expect(plots.nth(i)).to_have_attribute(
            "data-points", re.compile(r"[1-9]\d*"), timeout=REPORT_TIMEOUT_MS
        )
        expect(plots.nth(i).locator("canvas")).to_have_count(1)
    maps = page.get_by_test_id("report-maps").locator("figure.map canvas")
    expect(maps).to_have_count(7, timeout=REPORT_TIMEOUT_MS)
    # the canvases are painted (not blank): sample a pixel in the map area
    painted = maps.first.evaluate(
        "c => { const d = c.getContext('2d').getImageData(200, 110, 1, 1).data; return d[3] > 0; }"
    )
    assert painted
    expect(page.get_by_test_id("report-metrics")).to_contain_text("energy")
    shot(page, "report")


def test_mcap_download_is_valid_mcap(
    page: Any, stack: Stack, tmp_path: Path, complete_flight: str
) -> None:
    from mcap.reader import make_reader

    open_app(page, stack, f"flights/{complete_flight}", token=False)
    with page.expect_download() as dl:
        page.get_by_role("link", name="Download MCAP").click()
    path = tmp_path / "flight.mcap"
    dl.value.save_as(str(path))
    with path.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count > 100
        topics = {c.topic for c in summary.channels.values()}
        n = sum(1 for _ in reader.iter_messages())
    assert n == summary.statistics.message_count
    assert all(t.startswith("/") for t in topics), topics


def test_flight_delete_needs_confirmation(page: Any, stack: Stack, complete_flight: str) -> None:
    expect = _expect()
    open_app(page, stack, "flights", token=True)
    row = page.locator(f"tr[data-flight='{complete_flight}']")
    row.get_by_role("button", name="Delete").click()
    page.keyboard.press("Escape")  # the confirmation is a dialog: Esc cancels
    expect(page.locator("dialog")).to_have_count(0)
    expect(row).to_have_count(1)
    row.get_by_role("button", name="Delete").click()
    page.get_by_role("button", name="Cancel").click()
    expect(row).to_have_count(1)
    row.get_by_role("button", name="Delete").click()
    _confirm(page)
    expect(page.get_by_test_id("flights-msg")).to_have_text(re.compile("Deleted the flight"))
    expect(row).to_have_count(0)


def test_link_lost_banner_on_every_page(page: Any, stack: Stack) -> None:
    """Last: it ends the simulator."""
    expect = _expect()
    open_app(page, stack, "live", token=False)
    stack.stop("sim")
    base = page.url.split("#")[0]
    for route, name in (
        ("#/live", "link-lost-live"),
        ("#/trajectories", None),
        ("#/flights", None),
    ):
        page.goto(base + route)
        banner = page.get_by_test_id("link-banner")
        expect(banner).to_be_visible(timeout=30_000)
        expect(banner).to_have_text(re.compile("link lost|Waiting for the vehicle"))
        if name:
            shot(page, name)
