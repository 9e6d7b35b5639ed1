"""Recorded flights through the API: MCAP download with HTTP Range, delete, unreadable files,
and crash recovery of a `kill -9`-ed `voliro-gcs serve`.

A real ground station (uvicorn in a thread, or the CLI in a subprocess) and the PX4-like UDP
test peer (conftest.FakeVehicle).
"""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from mcap.reader import make_reader
from test_api_support import (
    AUTH,
    TOKEN,
    GcsServer,
    free_tcp_port,
    make_settings,
    wait_until,
)

MCAP_MAGIC = b"\x89MCAP0\r\n"


def _status(c: httpx.Client, flight_id: str) -> str | None:
    r = c.get(f"/api/flights/{flight_id}")
    return str(r.json()["status"]) if r.status_code == 200 else None


@pytest.fixture
def gcs(gcs_port: int, tmp_path: Path, database_url: str) -> Iterator[GcsServer]:
    """On SQLite and on PostgreSQL (conftest's ``database_url``)."""
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port, database_url=database_url))
    server.start()
    yield server
    server.stop()


def _record(c: httpx.Client, seconds: float) -> str:
    r = c.post("/api/recording/start", headers=AUTH)
    assert r.status_code == 200, r.text
    flight_id = str(r.json()["flight_id"])
    time.sleep(seconds)
    assert c.post("/api/recording/stop", headers=AUTH).status_code == 200
    wait_until(lambda: _status(c, flight_id) == "complete", 10.0, "flight complete")
    return flight_id


def test_flights_api_mcap_download_ranges(gcs: GcsServer, fake_vehicle: Any) -> None:
    gcs.wait_link("connected")
    with gcs.client() as c:
        flight_id = _record(c, 1.0)
        url = f"/api/flights/{flight_id}/mcap"
        whole = c.get(url)
        assert whole.status_code == 200
        assert whole.headers["accept-ranges"] == "bytes"
        assert int(whole.headers["content-length"]) == len(whole.content)
        data = whole.content
        size = len(data)
        assert data[:8] == MCAP_MAGIC and data[-8:] == MCAP_MAGIC
        reader = make_reader(io.BytesIO(data))
        assert sum(1 for _ in reader.iter_messages(topics=["/mavlink/raw"])) > 10
        cases = {
            "bytes=0-7": (0, 7),
            "bytes=-8": (size - 8, size - 1),  # suffix: the last 8 bytes
            "bytes=100-": (100, size - 1),  # open-ended
            f"bytes=10-{size + 1000}": (10, size - 1),  # an end past the file is clipped
        }
        for header, (start, end) in cases.items():
            r = c.get(url, headers={"Range": header})
            assert r.status_code == 206, (header, r.status_code)
            assert r.headers["content-range"] == f"bytes {start}-{end}/{size}", header
            assert r.content == data[start : end + 1], header
        for header in (f"bytes={size}-", "bytes=9-3", "bytes=-0", "bytes=-", "bytes=0-1,4-5",
                       'bytes="0-1', "items=0-1"):  # fmt: skip
            r = c.get(url, headers={"Range": header})
            assert r.status_code == 416, (header, r.status_code)
            assert r.headers["content-range"] == f"bytes */{size}", header
            assert "Range" in r.json()["detail"], header  # JSON that names the problem


def test_flights_api_delete_removes_file_row_and_report(gcs: GcsServer, fake_vehicle: Any) -> None:
    gcs.wait_link("connected")
    with gcs.client() as c:
        flight_id = _record(c, 0.8)
        path = gcs.services.catalog.path_of(flight_id)
        assert c.get(f"/api/flights/{flight_id}/report").status_code == 200  # now cached
        assert gcs.services.report_jobs.cached(flight_id, path) is not None
        # A flight still being recorded is neither deleted nor reported.
        recording = c.post("/api/recording/start", headers=AUTH).json()["flight_id"]
        r = c.delete(f"/api/flights/{recording}", headers=AUTH)
        assert r.status_code == 409 and "still recording" in r.json()["detail"]
        assert c.get(f"/api/flights/{recording}/report").status_code == 409
        assert c.post("/api/recording/stop", headers=AUTH).status_code == 200
        # Without the token nothing happens.
        assert c.delete(f"/api/flights/{flight_id}").status_code == 401
        assert path.is_file() and _status(c, flight_id) == "complete"
        r = c.delete(f"/api/flights/{flight_id}", headers=AUTH)
        assert r.status_code == 204
        assert not path.exists()
        assert not (gcs.services.report_jobs.cache.dir / f"{flight_id}.json").exists()
        assert c.get(f"/api/flights/{flight_id}").status_code == 404
        assert c.get(f"/api/flights/{flight_id}/mcap").status_code == 404
        assert c.get(f"/api/flights/{flight_id}/report").status_code == 404
        assert c.delete(f"/api/flights/{flight_id}", headers=AUTH).status_code == 404
        assert flight_id not in {f["id"] for f in c.get("/api/flights").json()}


def test_flights_api_report_of_unreadable_file_is_422_naming_it(
    gcs: GcsServer, fake_vehicle: Any
) -> None:
    gcs.wait_link("connected")
    with gcs.client() as c:
        flight_id = _record(c, 0.5)
        path = gcs.services.catalog.path_of(flight_id)
        path.write_bytes(b"not an mcap file at all")  # e.g. replaced on disk by hand
        r = c.get(f"/api/flights/{flight_id}/report")
        assert r.status_code == 422, r.text
        assert flight_id in r.json()["detail"] and str(path.name) in r.json()["detail"]
        assert c.get("/api/flights").status_code == 200  # the catalog is untouched


def test_flights_api_report_made_in_the_analysis_process_which_is_replaced_when_killed(
    gcs: GcsServer, fake_vehicle: Any
) -> None:
    """Reports are computed in a child process (not a thread next to the setpoint stream);
    a child killed mid-life (the OOM killer) is replaced and the report still served."""
    gcs.wait_link("connected")
    with gcs.client() as c:
        flight_id = _record(c, 1.0)
        first = c.get(f"/api/flights/{flight_id}/report")
        assert first.status_code == 200, first.text
        children = gcs.services.analysis.child_pids()
        assert children and os.getpid() not in children
        for pid in children:
            os.kill(pid, signal.SIGKILL)
        wait_until(
            lambda: all(not Path(f"/proc/{pid}").exists() for pid in children), 5.0, "child gone"
        )
        gcs.services.report_jobs.forget(flight_id)  # not the cached copy: a new computation
        again = c.get(f"/api/flights/{flight_id}/report")
        assert again.status_code == 200, again.text
        assert again.json() == first.json()
        assert set(gcs.services.analysis.child_pids()).isdisjoint(children)
        maps = c.get("/api/analysis/maps", params={"n": 50})  # the maps use the same child
        assert maps.status_code == 200 and len(maps.json()["eta_p"]) == 50
        # without an analysis process: 503 naming it, not a 500
        gcs.services.analysis.close()
        gcs.services.report_jobs.forget(flight_id)
        for url in (f"/api/flights/{flight_id}/report", "/api/analysis/maps?n=60"):
            r = c.get(url)
            assert r.status_code == 503 and "analysis worker is closed" in r.text, (url, r.text)


def test_flights_api_report_equals_the_cli_report(gcs: GcsServer, fake_vehicle: Any) -> None:
    """`voliro-gcs report FLIGHT.mcap --json` prints the report the API serves."""
    gcs.wait_link("connected")
    with gcs.client() as c:
        flight_id = _record(c, 1.0)
        api = c.get(f"/api/flights/{flight_id}/report")
    assert api.status_code == 200
    path = gcs.services.catalog.path_of(flight_id)
    code = "import sys; from voliro_gcs.cli import main; sys.exit(main(sys.argv[1:]))"
    out = subprocess.run(
        [sys.executable, "-c", code, "report", str(path), "--json"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    cli = json.loads(out.stdout)
    assert cli == api.json()
    assert cli["metrics"]["energy_j"] is not None  # a report with content, not two empty ones


def _serve(
    data_dir: Path, link_port: int, port: int, database_url: str
) -> subprocess.Popen[str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    env["VOLIRO_GCS_DATABASE_URL"] = database_url
    return subprocess.Popen(
        [
            sys.executable, "-m", "voliro_gcs.cli", "serve",
            "--link", f"udpin://127.0.0.1:{link_port}", "--host", "127.0.0.1",
            "--port", str(port), "--viser-port", str(free_tcp_port()),
            "--data-dir", str(data_dir), "--token", TOKEN, "--log-level", "warning",
        ],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip


def _health(base: str, timeout_s: float = 180.0) -> dict[str, Any]:
    """/api/health of `voliro-gcs serve` once it answers (a refused connection is "not yet")."""
    health: dict[str, Any] = wait_until(
        lambda: httpx.get(f"{base}/api/health", timeout=2.0).json(),
        timeout_s,
        "voliro-gcs serve to come up",
        poll_s=0.2,
        retry_on=(httpx.TransportError,),
    )
    return health


@pytest.mark.slow
def test_flights_api_serve_killed_mid_flight_recovers_it_on_restart(
    gcs_port: int, fake_vehicle: Any, tmp_path: Path, database_url: str
) -> None:
    """`kill -9` of `voliro-gcs serve` while recording; the next start finds the file,
    rewrites it into a valid MCAP and lists it "recovered" with its summary metrics. (How much
    is kept, everything handed to the OS, is test_recorder_recovery's deterministic check; a
    wall-clock bound here would measure the machine's load.)"""
    port = free_tcp_port()
    base = f"http://127.0.0.1:{port}"
    proc = _serve(tmp_path, gcs_port, port, database_url)
    try:
        _health(base)
        wait_until(lambda: _health(base)["link"]["state"] == "connected", 15.0, "link connected")
        r = httpx.post(f"{base}/api/recording/start", headers=AUTH, timeout=5.0)
        assert r.status_code == 200, r.text
        flight_id = r.json()["flight_id"]
        recorded_s = 3.0
        time.sleep(recorded_s)
        proc.send_signal(signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(10)
    proc = _serve(tmp_path, gcs_port, port, database_url)
    try:
        _health(base)
        with httpx.Client(base_url=base, timeout=30.0) as c:
            wait_until(lambda: _status(c, flight_id) == "recovered", 30.0, "flight recovered")
            flight = c.get(f"/api/flights/{flight_id}").json()
            report = c.get(f"/api/flights/{flight_id}/report")
            data = c.get(f"/api/flights/{flight_id}/mcap").content
    finally:
        proc.terminate()
        _out, err = proc.communicate(timeout=120)  # shutdown waits for the recovered summary
    assert "Traceback" not in err, err
    assert flight["duration_s"] is not None
    assert 0.0 < flight["duration_s"] <= recorded_s + 0.5, flight
    assert flight["energy_j"] is not None
    assert report.status_code == 200, report.text
    summary = make_reader(io.BytesIO(data)).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 100


def test_app_shortens_the_gil_switch_interval_while_it_runs(gcs_port: int, tmp_path: Path) -> None:
    """The setpoint stream's thread gets the GIL within about 1 ms (app.GIL_SWITCH_INTERVAL_S)
    while the app runs; the interpreter's previous value is back after it stops."""
    from voliro_gcs.app import GIL_SWITCH_INTERVAL_S

    before = sys.getswitchinterval()
    assert before > GIL_SWITCH_INTERVAL_S
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port)).start()
    try:
        assert sys.getswitchinterval() == pytest.approx(GIL_SWITCH_INTERVAL_S)
    finally:
        server.stop()
    assert sys.getswitchinterval() == pytest.approx(before)
