"""Crash safety: a recording process killed with SIGKILL is recovered on the next start."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.recorder import FlightRecorder, recover_file
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
HERE = Path(__file__).resolve().parent
IDENTITY = (1.0, 0.0, 0.0, 0.0)

CHILD = textwrap.dedent(
    """
    import sys, time
    sys.path.insert(0, {here!r})
    from conftest import SyntheticFeed
    from voliro_gcs.catalog import FlightCatalog
    from voliro_gcs.recorder import FlightRecorder
    from voliro_gcs.state import VehicleStateTracker
    from voliro_core.model import VehicleModel

    model = VehicleModel.default()
    rec = FlightRecorder({flights!r}, FlightCatalog({url!r}), model, compute_summary=False)
    rec.tracker = tracker = VehicleStateTracker(model)
    feed = SyntheticFeed(tracker, rec)
    print("FLIGHT", rec.start("arm"), flush=True)
    ident = (1.0, 0.0, 0.0, 0.0)
    i = 0
    while True:
        for _ in range(5):
            feed.step(0.02, pos_enu=(0.0, 0.0, 1.5), q_enu=ident, sp_pos_enu=(0.0, 0.0, 1.5),
                      sp_q_enu=ident, heartbeat=i % 10 == 0)
            i += 1
        writer = rec._writer
        print("COUNT", writer.message_count, writer.written_message_count, flush=True)
        time.sleep(0.1)
    """
)


def _count_messages(path: Path) -> int:
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    return int(summary.statistics.message_count)


def _has_summary(path: Path) -> bool:
    try:
        with open(path, "rb") as f:
            return make_reader(f).get_summary() is not None
    except Exception:
        return False


@pytest.mark.slow
def test_recorder_kill9_recovered_losing_at_most_about_1s(tmp_path: Path) -> None:
    """Kill -9 mid-flight: every message in a chunk the writer had handed to the OS (it does so
    at least every flush interval, 1 s) is in the recovered file, and nothing is invented.
    The child runs until two such flushes past 1.5 s of vehicle time were reported, however
    slow the machine is."""
    url = f"sqlite:///{tmp_path / 'catalog.sqlite'}"
    flights = tmp_path / "flights"
    code = CHILD.format(here=str(HERE), flights=str(flights), url=url)
    child = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    counts: list[tuple[int, int]] = []  # (messages given to the writer, written to the OS)
    flight_id = ""
    deadline = time.monotonic() + 120.0
    try:
        assert child.stdout is not None
        for line in child.stdout:
            kind, *rest = line.split()
            if kind == "FLIGHT":
                flight_id = rest[0]
            elif kind == "COUNT":
                counts.append((int(rest[0]), int(rest[1])))
                # each COUNT line is 0.1 s of vehicle time; wait for two flushes after 1.5 s
                flushes = {w for _, w in counts[15:]}
                if len(counts) > 15 and len(flushes - {counts[15][1]}) >= 2:
                    break
            assert time.monotonic() < deadline, f"no two flushes in 120 s: {counts[-3:]}"
        os.kill(child.pid, signal.SIGKILL)
    finally:
        child.kill()
        child.wait(10)
    assert child.returncode == -signal.SIGKILL and flight_id
    path = flights / f"{flight_id}.mcap"
    assert not _has_summary(path)  # truncated: no summary, no footer

    catalog = FlightCatalog(url)
    try:
        assert catalog.get(flight_id).status == "recording"
        recorder = FlightRecorder(flights, catalog, MODEL)
        assert recorder.recover() == [flight_id]
        kept = _count_messages(path)
        assert kept >= counts[-1][1]  # everything handed to the OS before the kill
        assert kept <= counts[-1][0] + 200
        flight = catalog.get(flight_id)
        assert flight.status == "recovered" and flight.size_bytes == path.stat().st_size
        assert flight.duration_s is not None and flight.duration_s > 1.0  # summary computed
        assert compute_report(path, MODEL).metrics.pos_err_max_m == pytest.approx(0.0, abs=1e-6)
        assert recorder.recover() == []  # idempotent
    finally:
        catalog.close()


def test_recorder_recover_catalogs_unknown_truncated_file(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    flights = tmp_path / "flights"
    rec = FlightRecorder(flights, catalog, MODEL, compute_summary=False, flush_interval_s=0.0)
    rec.tracker = tracker = VehicleStateTracker(MODEL)
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("manual")
    for i in range(300):
        pose = dict(pos_enu=(0, 0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0, 0, 1.5), sp_q_enu=IDENTITY)
        feed.step(0.02, heartbeat=i % 10 == 0, **pose)
    rec.stop()
    full = rec.path_of(flight_id)
    total = _count_messages(full)
    # a torn copy under a new id the catalog does not know
    other_id = flight_id[:-6] + "abcdef"
    torn = flights / f"{other_id}.mcap"
    data = full.read_bytes()
    torn.write_bytes(data[: int(len(data) * 0.6)])
    recovered = FlightRecorder(flights, catalog, MODEL).recover()
    assert recovered == [other_id]
    assert 0 < _count_messages(torn) < total
    assert catalog.get(other_id).status == "recovered"


def test_recover_file_keeps_a_complete_file_whole(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    rec = FlightRecorder(tmp_path, catalog, MODEL, compute_summary=False)
    rec.tracker = tracker = VehicleStateTracker(MODEL)
    feed = synthetic_feed(tracker, rec)
    fid = rec.start()
    for _ in range(50):
        feed.step(0.02, pos_enu=(0, 0, 1), q_enu=IDENTITY, sp_pos_enu=(0, 0, 1), sp_q_enu=IDENTITY)
    rec.stop()
    path = rec.path_of(fid)
    before = _count_messages(path)
    shutil.copy(path, tmp_path / "copy.mcap")
    stats = recover_file(tmp_path / "copy.mcap")
    assert stats.complete and stats.messages == before == _count_messages(tmp_path / "copy.mcap")


def test_recorder_recover_leaves_files_that_are_not_mcap_untouched(
    tmp_path: Path, catalog: Any, caplog: pytest.LogCaptureFixture
) -> None:
    """Docs/operations.md: recovery never replaces a file it cannot recognise as MCAP; it
    lists it (``unrecognised_files``, /api/health) and logs it. Its catalog row turns
    "error"; leftovers of an interrupted recovery or recording are removed."""
    import datetime as dt
    import logging

    flights = tmp_path / "flights"
    flights.mkdir()
    junk = b"this is not a recording\n" * 100
    unknown = flights / "20261201T000000Z-aaaaaa.mcap"  # not in the catalog
    unknown.write_bytes(junk)
    listed = flights / "20261201T000001Z-bbbbbb.mcap"  # catalogued as still recording
    listed.write_bytes(b"\x89MCAP0\r\n" + junk)  # the magic, but no Header record
    catalog.add(listed.stem, listed, dt.datetime(2026, 12, 1, tzinfo=dt.UTC))
    empty = flights / "20261201T000002Z-cccccc.mcap"
    empty.write_bytes(b"")
    (flights / "20261201T000003Z-dddddd.mcap.recovering").write_bytes(b"")
    (flights / "20261201T000003Z-dddddd.mcap.reserve").write_bytes(bytes(100))
    rec = FlightRecorder(flights, catalog, MODEL)
    with caplog.at_level(logging.WARNING):
        assert rec.recover() == []
    assert sorted(rec.unrecognised_files) == sorted([unknown.name, listed.name, empty.name])
    assert unknown.read_bytes() == junk
    assert listed.read_bytes() == b"\x89MCAP0\r\n" + junk
    assert empty.read_bytes() == b""
    assert sorted(p.name for p in flights.iterdir()) == sorted(
        [unknown.name, listed.name, empty.name]
    )
    assert catalog.get(listed.stem).status == "error"
    assert catalog.get(unknown.stem) is None
    logged = " ".join(r.getMessage() for r in caplog.records)
    assert all(f"left {flights / n} untouched" in logged for n in rec.unrecognised_files)


def test_recorder_recover_lists_unrecognised_files_in_health(
    tmp_path: Path, gcs_port: int
) -> None:
    from _support.gcs_server import GcsServer, make_settings

    flights = tmp_path / "data" / "flights"
    flights.mkdir(parents=True)
    junk = flights / "20261201T000000Z-aaaaaa.mcap"
    junk.write_bytes(b"PK\x03\x04 a zip, not a recording")
    settings = make_settings(
        tmp_path / "data", gcs_port, link_lost_after_s=0.7, recording_end_after_lost_s=5.0
    )
    server = GcsServer(settings).start()
    try:
        assert server.services.link.lost_after_s == 0.7  # the settings reach the link
        assert server.services.recorder.end_after_lost_s == 5.0
        with server.client() as c:
            health = c.get("/api/health").json()
            assert health["unrecognised_flight_files"] == [junk.name]
            assert c.get("/api/flights").json() == []
    finally:
        server.stop()
    assert junk.read_bytes() == b"PK\x03\x04 a zip, not a recording"
