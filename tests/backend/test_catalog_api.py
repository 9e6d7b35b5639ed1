"""The flight catalog through the API: completed flights carry their summary metrics.

A real ground station (uvicorn) and the PX4-like UDP test peer (_support.px4_peers.FakeVehicle).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.waiting import wait_for

# The summary is real work in the analysis process (started on first use): generous on a
# loaded machine, as every wait for real work is.
SUMMARY_TIMEOUT_S = 60.0
SUMMARY_METRICS = (
    "duration_s", "energy_j", "pos_err_max_m", "att_err_max_deg", "eta_p_mean", "eta_f_mean",
)  # fmt: skip


@pytest.fixture
def gcs(gcs_port: int, tmp_path: Path, database_url: str) -> Iterator[GcsServer]:
    """On SQLite and on PostgreSQL (conftest's ``database_url``)."""
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port, database_url=database_url))
    server.start()
    yield server
    server.stop()


def _flight(c: httpx.Client, flight_id: str) -> dict[str, Any]:
    flights = {f["id"]: f for f in c.get("/api/flights").json()}
    return dict(flights[flight_id])


def test_catalog_api_flight_list_has_summary_metrics_after_disarm(
    gcs: GcsServer, fake_vehicle: Any
) -> None:
    gcs.wait_link("connected")
    with gcs.client() as c:
        assert c.post("/api/commands/arm", headers=AUTH).status_code == 200
        wait_for(lambda: c.get("/api/recording").json()["recording"], 5.0, "recording on arm")
        flight_id = c.get("/api/recording").json()["flight_id"]
        time.sleep(1.5)
        assert c.post("/api/commands/disarm", headers=AUTH).status_code == 200
        wait_for(lambda: not c.get("/api/recording").json()["recording"], 5.0, "stop on disarm")
        # The summary is computed off the receive thread; the flight turns "complete" with it.
        wait_for(
            lambda: _flight(c, flight_id)["status"] != "recording",
            SUMMARY_TIMEOUT_S,
            "flight complete",
        )
        flight = _flight(c, flight_id)
        report = c.get(f"/api/flights/{flight_id}/report").json()
    assert flight["status"] == "complete"
    missing = [k for k in SUMMARY_METRICS if flight[k] is None]
    assert not missing, f"completed flight listed without {missing}: {flight}"
    m = report["metrics"]
    assert flight["duration_s"] == pytest.approx(report["duration_s"])
    for key in ("energy_j", "pos_err_max_m", "att_err_max_deg", "eta_p_mean", "eta_f_mean"):
        assert flight[key] == pytest.approx(m[key]), key
    assert flight["pos_err_max_m"] == pytest.approx(0.1, abs=1e-3)  # the peer's setpoint offset


def test_catalog_api_manual_recording_listed_with_summary_after_stop(
    gcs: GcsServer, fake_vehicle: Any
) -> None:
    gcs.wait_link("connected")
    with gcs.client() as c:
        started = time.monotonic()
        r = c.post("/api/recording/start", headers=AUTH)
        assert r.status_code == 200, r.text
        flight_id = r.json()["flight_id"]
        time.sleep(1.0)
        r = c.post("/api/recording/stop", headers=AUTH)
        assert r.status_code == 200 and r.json()["recording"] is False
        recorded_within_s = time.monotonic() - started
        wait_for(
            lambda: _flight(c, flight_id)["status"] != "recording",
            SUMMARY_TIMEOUT_S,
            "flight complete",
        )
        flight = _flight(c, flight_id)
    assert flight["status"] == "complete"
    # the recording's own span: at most the time between the requests (+ clock slack)
    assert flight["duration_s"] is not None
    assert 0.5 < flight["duration_s"] < recorded_within_s + 0.5
    assert flight["energy_j"] is not None and flight["energy_j"] > 0.0


def test_catalog_api_manual_recording_running_at_shutdown_is_finalised(
    gcs_port: int, fake_vehicle: Any, tmp_path: Path, database_url: str
) -> None:
    """Services.stop() closes the recorder: the file is finished and catalogued complete."""
    from mcap.reader import make_reader
    from voliro_gcs.catalog import FlightCatalog

    settings = make_settings(tmp_path / "gcs", gcs_port, database_url=database_url)
    server = GcsServer(settings).start()
    try:
        server.wait_link("connected")
        with server.client() as c:
            flight_id = c.post("/api/recording/start", headers=AUTH).json()["flight_id"]
            time.sleep(1.0)
    finally:
        server.stop()  # still recording
    catalog = FlightCatalog(settings.resolved_database_url, root=settings.data_dir)
    try:
        flight = catalog.get(flight_id)
        path = catalog.path_of(flight_id)
    finally:
        catalog.close()
    assert flight is not None and flight.status == "complete"
    assert flight.duration_s is not None and flight.energy_j is not None
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None  # closed, not torn
    assert flight.size_bytes == path.stat().st_size
