"""Report speed pieces: the channels-only read through the MCAP indexes, the per-flight disk
cache (hit, invalidation, atomic), and the progress the API reports while a report is made.

Recordings are written by the real FlightRecorder (raw MAVLink + typed topics, zstd chunks)
from the PX4-like synthetic feed; the API test drives a real uvicorn with a real PX4 log.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.analysis.cache import ReportCache, cached_report
from voliro_gcs.analysis.mcap_index import read_topics
from voliro_gcs.analysis.records import RECORD_TYPES
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
PX4_V115 = Path(__file__).resolve().parents[1] / "data" / "px4" / "sample_px4_events.ulg"


def _record(tmp_path: Path, catalog: Any, feed_cls: Any, steps: int = 1500) -> Path:
    # small chunks: the flight spans many, so the index read crosses chunk boundaries
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = feed_cls(tracker, rec)
    flight_id = rec.start("manual")
    assert rec._writer is not None
    rec._writer.chunk_size_bytes = 64 * 1024
    for i in range(steps):
        feed.step(
            0.02, heartbeat=i % 10 == 0, pos_enu=(0.01 * i, 0.0, 1.5), q_enu=(1.0, 0, 0, 0),
            sp_pos_enu=(0.0, 0.0, 1.5), sp_q_enu=(1.0, 0, 0, 0), tilt=0.1,
        )  # fmt: skip
    rec.stop()
    return rec.path_of(flight_id)


def test_channels_read_through_the_index_equals_the_mcap_readers_full_read(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    path = _record(tmp_path, catalog, synthetic_feed)
    topics = list(RECORD_TYPES)
    full: dict[str, list[tuple[int, bytes]]] = {t: [] for t in topics}
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and len(summary.chunk_indexes) > 3
        every = 0
        for _schema, channel, message in reader.iter_messages(log_time_order=False):
            every += 1
            if channel.topic in full:
                full[channel.topic].append((message.log_time, message.data))
        fractions: list[float] = []
        got = read_topics(f, summary, topics, fractions.append)
    assert sum(len(v) for v in full.values()) < every  # the raw MAVLink channels are skipped
    for t in topics:
        assert list(zip(got[t].log_time_ns, got[t].data, strict=True)) == full[t], t
    assert fractions == sorted(fractions) and fractions[-1] == 1.0
    assert len(fractions) == len({c.chunk_start_offset for c in summary.chunk_indexes})


def test_report_cache_hit_and_invalidation(
    tmp_path: Path, catalog: Any, synthetic_feed: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = _record(tmp_path, catalog, synthetic_feed, steps=500)
    cache_dir = tmp_path / "reports"
    first = cached_report(cache_dir, "f1", path, MODEL)
    assert json.loads(first) == json.loads(compute_report(path, MODEL).model_dump_json())
    assert sorted(p.name for p in cache_dir.iterdir()) == ["f1.json"]  # no progress, no temp
    calls: list[Path] = []
    import voliro_gcs.analysis.report as report_mod

    real = report_mod.compute_report

    def counting(p: Path, model: VehicleModel, progress: Any = None) -> Any:
        calls.append(p)
        return real(p, model, progress)

    monkeypatch.setattr(report_mod, "compute_report", counting)
    assert cached_report(cache_dir, "f1", path, MODEL) == first and calls == []  # a hit
    # another vehicle config: stale
    mass = dataclasses.replace(MODEL.params.mass, mass_kg=MODEL.params.mass.mass_kg + 1.0)
    heavier = VehicleModel(dataclasses.replace(MODEL.params, mass=mass))
    cached_report(cache_dir, "f1", path, heavier)
    assert len(calls) == 1
    # the file changed (rewritten: another size and mtime): stale, recomputed
    st = path.stat()
    os.utime(path, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000_000))
    assert ReportCache(cache_dir).load("f1", path, MODEL) is None
    again = cached_report(cache_dir, "f1", path, MODEL)
    assert len(calls) == 2 and json.loads(again) == json.loads(first)
    assert ReportCache(cache_dir).load("f1", path, MODEL) == again
    # a torn entry (not ours: a crash cannot leave one, writes are renames) is a miss
    entry = cache_dir / "f1.json"
    entry.write_bytes(entry.read_bytes()[:100])
    assert ReportCache(cache_dir).load("f1", path, MODEL) is None
    ReportCache(cache_dir).forget("f1")
    assert not entry.exists()


def test_report_progress_reaches_one_in_order(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    path = _record(tmp_path, catalog, synthetic_feed, steps=500)
    seen: list[float] = []
    compute_report(path, MODEL, seen.append)
    assert seen and seen == sorted(seen) and seen[-1] == 1.0
    assert any(0.0 < f < 1.0 for f in seen)  # reading reports as it goes
    assert all(0.0 <= f <= 1.0 for f in seen)


# ---------------------------------------------------------------------- API
@pytest.fixture
def gcs(gcs_port: int, tmp_path: Path) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path / "gcs", gcs_port)).start()
    yield server
    server.stop()


def test_report_api_async_progress_then_the_same_report_cached(gcs: GcsServer) -> None:
    with gcs.client() as c:
        files = {"file": (PX4_V115.name, PX4_V115.read_bytes(), "application/octet-stream")}
        r = c.post("/api/flights/import", files=files, headers=AUTH)
        assert r.status_code == 201, r.text
        flight_id = r.json()["id"]
        url = f"/api/flights/{flight_id}/report"
        prefer = {"Prefer": "respond-async"}
        first = c.get(url, headers=prefer)  # nothing cached: the computation starts
        assert first.status_code == 202, first.text
        assert first.json()["state"] == "computing" and 0.0 <= first.json()["progress"] <= 1.0
        assert first.headers["retry-after"] == "1"
        deadline = time.monotonic() + 120.0
        got: httpx.Response = first
        while got.status_code == 202 and time.monotonic() < deadline:
            assert 0.0 <= got.json()["progress"] <= 1.0
            time.sleep(0.05)
            got = c.get(url, headers=prefer)
        assert got.status_code == 200, got.text
        cache_file = gcs.settings.data_dir / "reports" / f"{flight_id}.json"
        assert cache_file.is_file()
        plain = c.get(url)  # without Prefer: the 200 body as before, from the cache
        assert plain.status_code == 200 and plain.json() == got.json()
        assert plain.json()["flight_id"] == flight_id and "metrics" in plain.json()
        assert c.delete(f"/api/flights/{flight_id}", headers=AUTH).status_code == 204
        assert not cache_file.exists()
