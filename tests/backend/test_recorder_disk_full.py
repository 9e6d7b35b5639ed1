"""A real full disk: flights/ on a 256 KiB tmpfs under a real uvicorn and a real UDP vehicle.

Arming starts a recording that fills the disk; the recording ends in the error state shown by
/api/recording, /api/health and /api/state, the catalog row is "error", the file is a valid
MCAP of what was written, nothing else is left in flights/, one log line says it, and once
space is back a new recording starts. Needs root (mount); skipped where mounting is refused.
"""

from __future__ import annotations

import logging
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.waiting import wait_for
from mcap.reader import make_reader

TMPFS_SIZE = "256k"


@pytest.fixture
def tiny_flights_dir(tmp_path: Path) -> Iterator[Path]:
    data = tmp_path / "data"
    flights = data / "flights"
    flights.mkdir(parents=True)
    try:
        mounted = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", f"size={TMPFS_SIZE}", "tmpfs", str(flights)],
            capture_output=True,
            text=True,
            timeout=30,
        )
    except (FileNotFoundError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot mount a tmpfs here: {exc}")
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
    try:
        yield flights
    finally:
        subprocess.run(["umount", "-l", str(flights)], capture_output=True, timeout=30)


def _fill_by_arming(c: Any) -> dict[str, Any]:
    """Arm; wait for the recording to start and to end in its error state; its status."""
    assert c.post("/api/commands/arm", headers=AUTH).status_code == 200
    wait_for(lambda: c.get("/api/recording").json()["state"] != "idle", 15.0, "recording")
    status: dict[str, Any] = wait_for(
        lambda: (s := c.get("/api/recording").json())["state"] == "error" and s,
        120.0,
        "the disk full and the recording in its error state",
    )
    return status


@pytest.mark.slow
def test_recorder_disk_full_ends_recording_in_error_state_through_the_api(
    tiny_flights_dir: Path, gcs_port: int, fake_vehicle: Any, caplog: pytest.LogCaptureFixture
) -> None:
    data = tiny_flights_dir.parent
    server = GcsServer(make_settings(data, gcs_port)).start()
    try:
        server.wait_link("connected", 15.0)
        with server.client() as c, caplog.at_level(logging.INFO):
            status = _fill_by_arming(c)
            flight_id = status["flight_id"]
            assert status["recording"] is False
            assert "No space left on device" in status["error"]
            assert status["path"].endswith(f"{flight_id}.mcap")
            health = c.get("/api/health").json()
            assert health["status"] == "degraded" and health["recording"] == status
            live = c.get("/api/state").json()["recording"]
            assert live["state"] == "error" and live["active"] is False
            assert live["error"] == status["error"]
            flight = wait_for(
                lambda: (f := c.get(f"/api/flights/{flight_id}").json())["status"] == "error" and f,
                60.0,
                "the catalog row finalised",
            )
            path = tiny_flights_dir / f"{flight_id}.mcap"
            assert sorted(p.name for p in tiny_flights_dir.iterdir()) == [path.name]
            assert flight["size_bytes"] == path.stat().st_size
            with open(path, "rb") as f:
                reader = make_reader(f)
                summary = reader.get_summary()
                assert summary is not None and summary.statistics is not None
                count = sum(1 for _ in reader.iter_messages())
            assert count == summary.statistics.message_count > 100
            # the vehicle goes on talking, still armed: no new file, no further log lines
            wait_for(lambda: fake_vehicle.sent_counts.get("HEARTBEAT", 0) > 0, 5.0, "heartbeats")
            errors = [
                r
                for r in caplog.records
                if r.levelno >= logging.ERROR and r.name.startswith("voliro_gcs")
            ]
            assert len(errors) == 1 and flight_id in errors[0].getMessage(), errors
            assert not any(r.exc_info for r in caplog.records if r.name.startswith("voliro_gcs"))

            # space back (the failed flight deleted): a new recording starts and completes
            assert c.delete(f"/api/flights/{flight_id}", headers=AUTH).status_code in (200, 204)
            started = c.post("/api/recording/start", headers=AUTH)
            assert started.status_code == 200, started.text
            assert started.json()["state"] == "recording" and started.json()["error"] is None
            second = started.json()["flight_id"]
            assert c.post("/api/recording/stop", headers=AUTH).json()["state"] == "idle"
            wait_for(
                lambda: c.get(f"/api/flights/{second}").json()["status"] == "complete",
                60.0,
                "the second flight complete",
            )
    finally:
        server.stop()


@pytest.mark.slow
def test_recorder_disk_full_shows_rec_error_in_the_app(
    tiny_flights_dir: Path, gcs_port: int, fake_vehicle: Any, tmp_path: Path
) -> None:
    """The web app's header: REC while recording, REC ERROR with the message after."""
    from _support.browser_stack import CHROMIUM, FRONTEND_DIST, browser_context

    if not CHROMIUM.exists() or not (FRONTEND_DIST / "index.html").exists():
        pytest.skip("needs Chromium and the built frontend (make chromium, make frontend)")
    playwright_api = pytest.importorskip("playwright.sync_api")
    server = GcsServer(make_settings(tiny_flights_dir.parent, gcs_port)).start()
    try:
        server.wait_link("connected", 15.0)
        with (
            server.client() as c,
            playwright_api.sync_playwright() as pw,
            browser_context(pw, tmp_path / "chromium") as ctx,
        ):
            page = ctx.new_page()
            page.goto(f"{server.url}/#/live")
            pill = page.get_by_test_id("hdr-recording")
            status = _fill_by_arming(c)
            playwright_api.expect(pill).to_have_text("REC ERROR", timeout=15_000)
            playwright_api.expect(pill).to_be_visible()
            title = pill.get_attribute("title") or ""
            assert "No space left on device" in title and status["path"] in title
    finally:
        server.stop()
