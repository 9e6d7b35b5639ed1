"""The Import button and the report's review plots, in Debian's headless Chromium against the
real ground station (uvicorn, the built app) with a real PX4 log nobody here wrote
(tests/data/px4/sample_px4_events.ulg: PX4 v1.15 SITL, take-off, hold, RTL).

Each test sets up what it needs through the API (an imported flight) or the page itself; no
vehicle is needed (an imported flight has no live link)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.browser_stack import FRONTEND_DIST
from _support.gcs_server import TOKEN, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.served_browser import require_browser, solo_page
from journey_setup import UI_TIMEOUT_MS

pytestmark = [pytest.mark.browser, pytest.mark.slow]

PX4_LOG = Path(__file__).parents[1] / "data" / "px4" / "sample_px4_events.ulg"
IMPORT_TIMEOUT_MS = 180_000  # conversion and report of the upload (the analysis process)


@pytest.fixture
def server(tmp_path: Path) -> Iterator[GcsServer]:
    require_browser("the review test")
    s = GcsServer(make_settings(tmp_path, free_udp_port(), frontend_dir=FRONTEND_DIST)).start()
    try:
        yield s
    finally:
        s.stop()


@pytest.fixture
def page(tmp_path: Path, server: GcsServer) -> Iterator[Any]:
    with solo_page(tmp_path / "chromium-profile", UI_TIMEOUT_MS) as p:
        p.add_init_script(f"localStorage.setItem('voliro.token', {TOKEN!r})")
        yield p


def _imported(server: GcsServer) -> str:
    """The id of the PX4 log imported through the API."""
    with server.client() as c, open(PX4_LOG, "rb") as f:
        r = c.post(
            "/api/flights/import",
            files={"file": (PX4_LOG.name, f, "application/octet-stream")},
            headers={"Authorization": f"Bearer {TOKEN}"},
            timeout=IMPORT_TIMEOUT_MS / 1000,
        )
    assert r.status_code == 201, r.text
    return str(r.json()["id"])


def test_import_button_uploads_px4_log_with_progress_then_its_report_opens(
    page: Any, server: GcsServer
) -> None:
    from playwright.sync_api import expect

    page.goto(f"{server.url}/?view3d=0#/flights")
    page.evaluate(  # record every value the progress bar shows
        """() => { window.__progress = [];
            const bar = document.querySelector('[data-testid=import-progress]');
            new MutationObserver(() => window.__progress.push([bar.value, bar.max, bar.hidden]))
              .observe(bar, { attributes: true }); }"""
    )
    page.get_by_test_id("import-file").set_input_files(str(PX4_LOG))
    expect(page.get_by_test_id("import-msg")).to_contain_text(
        f"Imported {PX4_LOG.name}", timeout=IMPORT_TIMEOUT_MS
    )
    progress = page.evaluate("window.__progress")
    size = PX4_LOG.stat().st_size
    assert any(not hidden for _v, _m, hidden in progress), progress  # the bar was shown
    # and filled: the whole request body (the file and its multipart framing) sent
    assert any(float(v) == float(m) >= size for v, m, _h in progress), progress
    with server.client() as c:
        flights = c.get("/api/flights").json()
    assert [f["source"] for f in flights] == ["ulog"]
    expect(page.locator(f"tr[data-flight='{flights[0]['id']}']")).to_be_visible()
    page.get_by_test_id("import-report").click()
    expect(page.get_by_test_id("mode-legend")).to_contain_text("TAKEOFF")
    expect(page.get_by_test_id("report-metrics")).to_contain_text(flights[0]["id"])


def test_import_button_shows_the_servers_refusal_of_a_non_ulog(
    page: Any, server: GcsServer, tmp_path: Path
) -> None:
    from playwright.sync_api import expect

    bogus = tmp_path / "notes.ulg"
    bogus.write_text("these are not flight data\n")
    page.goto(f"{server.url}/?view3d=0#/flights")
    page.get_by_test_id("import-file").set_input_files(str(bogus))
    msg = page.get_by_test_id("import-msg")
    expect(msg).to_contain_text("was rejected")
    expect(msg).to_contain_text("not a ULog file")
    with server.client() as c:
        assert c.get("/api/flights").json() == []


def test_report_of_px4_log_shades_modes_and_lists_messages_params_path_fft(
    page: Any, server: GcsServer
) -> None:
    from playwright.sync_api import expect

    flight_id = _imported(server)
    page.goto(f"{server.url}/?view3d=0#/flights/{flight_id}")
    plots = page.get_by_test_id("report-plots")
    position = plots.locator("figure[data-plot='position-actual-vs-setpoint']")
    expect(position).to_be_visible()
    # take-off, hold, RTL while armed: three bands on every time plot
    bands = plots.locator("figure[data-mode-bands]")
    expect(bands.first).to_be_visible()
    assert {b.get_attribute("data-mode-bands") for b in bands.all()} == {"3"}
    assert bands.count() == plots.locator("figure.plot").count()
    chips = page.get_by_test_id("mode-legend").locator(".mode-chip")
    assert [c.get_attribute("data-mode") for c in chips.all()] == ["TAKEOFF", "HOLD", "RTL"]
    log = page.get_by_test_id("message-log").locator("tbody tr")
    expect(log.first).to_be_visible()
    assert log.count() == 18  # the log's 18 logged messages
    expect(log.filter(has_text="Takeoff detected").first).to_be_visible()
    params = page.get_by_test_id("changed-params").locator("tbody tr")
    expect(params.first).to_be_visible()
    expect(page.locator("tr[data-param='BAT1_N_CELLS']")).to_contain_text("4")
    review = page.get_by_test_id("review-plots")
    expect(review.locator("figure[data-plot='xy-path'] canvas")).to_have_attribute(
        "aria-label", re.compile("top view")
    )
    expect(review.locator("figure[data-plot='3d-path'] canvas")).to_be_visible()
    fft = review.locator("figure[data-plot='angular-rate-fft']")
    expect(fft).to_be_visible()
    assert int(fft.get_attribute("data-points") or 0) > 100
    expect(fft).to_have_attribute("title", re.compile("FFT"))  # the hover explanation


def test_report_plot_url_scrolls_to_the_plot_and_survives_reload(
    page: Any, server: GcsServer
) -> None:
    from playwright.sync_api import expect

    flight_id = _imported(server)
    page.goto(f"{server.url}/?view3d=0#/flights/{flight_id}")
    fft = page.locator("figure[data-plot='angular-rate-fft']")
    link = fft.locator("a.plot-link")
    expect(link).to_have_attribute("href", f"#/flights/{flight_id}/angular-rate-fft")
    link.click()
    assert page.evaluate("location.hash") == f"#/flights/{flight_id}/angular-rate-fft"
    page.goto(f"{server.url}/?view3d=0#/flights/{flight_id}/angular-rate-fft")
    page.reload()
    expect(page.locator("figure[data-plot='angular-rate-fft']")).to_be_in_viewport()
    # the top of the page (the metrics) scrolled away: the plot, not just the page, is shown
    expect(page.get_by_test_id("report-metrics")).not_to_be_in_viewport()
