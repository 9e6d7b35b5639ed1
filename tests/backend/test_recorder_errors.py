"""Write errors while recording (ENOSPC injected into the writer's file): the recording ends in
the error state, what was written is kept and readable, nothing is left behind, and the next
recording starts once there is space. The same through a real tmpfs and uvicorn:
test_recorder_disk_full.py."""

from __future__ import annotations

import errno
import logging
import os
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.recorder import FlightRecorder, FlightWriter
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
IDENTITY = (1.0, 0.0, 0.0, 0.0)
POSE = dict(pos_enu=(0, 0, 1.5), q_enu=IDENTITY, sp_pos_enu=(0, 0, 1.5), sp_q_enu=IDENTITY)


class FullDisk:
    """The writer's file on a disk with ``free`` bytes left, shared with the writer's reserve
    file next to it: a write past the free room is short, the next raises ENOSPC, as a full
    file system behaves; truncating the file or deleting the reserve frees room again.
    ``stuck``: once full, every later write fails (another writer takes any room freed)."""

    def __init__(self, raw: Any, reserve: Path, free: int, stuck: bool = False) -> None:
        self.raw, self.reserve, self.stuck = raw, reserve, stuck
        self.total = raw.tell() + self._reserved() + free
        self.full = False
        self.writes_refused = 0

    def _reserved(self) -> int:
        return self.reserve.stat().st_size if self.reserve.exists() else 0

    def write(self, data: Any) -> int:
        room = self.total - self.raw.tell() - self._reserved()
        if (self.stuck and self.full) or room <= 0:
            self.full = True
            self.writes_refused += 1
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        n: int = self.raw.write(bytes(data[:room]))
        return n

    def fileno(self) -> int:
        return int(self.raw.fileno())

    def seek(self, offset: int) -> int:
        return int(self.raw.seek(offset))

    def close(self) -> None:
        self.raw.close()


def _recorder(tmp_path: Path, catalog: Any, **kwargs: Any) -> tuple[FlightRecorder, Any]:
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, **kwargs)
    rec.tracker = VehicleStateTracker(MODEL)
    return rec, rec.tracker


def _fill_disk(rec: FlightRecorder, free_bytes: int, stuck: bool = False) -> FullDisk:
    writer = rec._writer
    assert writer is not None
    writer.chunk_size_bytes = 16 * 1024  # several chunks before the disk is full
    disk = FullDisk(writer._file, writer._reserve_path, free_bytes, stuck)
    writer._file = disk  # type: ignore[assignment]
    return disk


def _feed_until_stopped(rec: FlightRecorder, feed: Any, max_steps: int = 20_000) -> None:
    for i in range(max_steps):
        feed.step(0.02, heartbeat=i % 10 == 0, **POSE)
        if not rec.active:
            return
    raise AssertionError("the disk never filled")


def _leftovers(flights: Path) -> list[str]:
    return sorted(p.name for p in flights.iterdir() if not p.name.endswith(".mcap"))


def test_recorder_enospc_ends_recording_in_error_state_keeping_a_readable_file(
    tmp_path: Path, catalog: Any, synthetic_feed: Any, caplog: pytest.LogCaptureFixture
) -> None:
    rec, tracker = _recorder(tmp_path, catalog, compute_summary=True)
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("arm")
    disk = _fill_disk(rec, free_bytes=200 * 1024)
    with caplog.at_level(logging.INFO):
        _feed_until_stopped(rec, feed)
        for i in range(200):  # the vehicle goes on talking: nothing more is written or logged
            feed.step(0.02, heartbeat=i % 10 == 0, **POSE)
    rec.wait_idle()
    path = rec.path_of(flight_id)

    state = tracker.snapshot().recording
    assert not state.active and state.state == "error" and state.flight_id == flight_id
    assert state.path == str(path) and "No space left on device" in (state.error or "")
    assert rec.error == state
    flight = catalog.get(flight_id)
    assert flight.status == "error" and flight.size_bytes == path.stat().st_size
    assert flight.duration_s is not None and flight.duration_s > 1.0  # its summary, from the file

    with open(path, "rb") as f:  # the official reader: summary, and every message counted
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        count = sum(1 for _ in reader.iter_messages())
    assert count == summary.statistics.message_count > 1000
    assert _leftovers(path.parent) == []
    errors = [r for r in caplog.records if r.levelno >= logging.ERROR]
    assert len(errors) == 1 and "No space left on device" in errors[0].getMessage(), errors
    assert not any(r.exc_info for r in caplog.records)  # no tracebacks
    assert disk.writes_refused == 1  # the writer stopped at the first refused write

    second = rec.start("manual")  # space is back (a fresh file): a new recording starts
    assert rec.active and rec.error is None
    assert tracker.snapshot().recording.state == "recording"
    rec.stop(wait_summary=True)
    assert catalog.get(second).status == "complete"


def test_recorder_enospc_without_room_for_the_summary_is_recovered_later(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    rec, tracker = _recorder(tmp_path, catalog, compute_summary=False)
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("arm")
    _fill_disk(rec, free_bytes=100 * 1024, stuck=True)
    _feed_until_stopped(rec, feed)
    path = rec.path_of(flight_id)
    assert catalog.get(flight_id).status == "error"
    assert tracker.snapshot().recording.state == "error"
    with open(path, "rb") as f:
        assert f.read(8) == b"\x89MCAP0\r\n"
    assert _leftovers(path.parent) == []

    # the next start (space is back): recovery finishes the file; the flight stays "error"
    later, _ = _recorder(tmp_path, catalog, compute_summary=False)
    assert later.recover() == [flight_id]
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics.message_count > 1000
    assert catalog.get(flight_id).status == "error"
    assert later.recover() == []  # a finished "error" file is left alone
    assert _leftovers(path.parent) == []


def test_recorder_start_on_a_full_disk_leaves_nothing_and_reports_the_error(
    tmp_path: Path, catalog: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    rec, tracker = _recorder(tmp_path, catalog)

    def refuse(self: FlightWriter) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(FlightWriter, "_write_header", refuse)
    with pytest.raises(OSError, match="No space left"):
        rec.start("manual")
    assert not rec.active and catalog.list() == []
    assert list((tmp_path / "flights").iterdir()) == []
    state = tracker.snapshot().recording
    assert state.state == "error" and "No space left on device" in (state.error or "")
    monkeypatch.undo()
    rec.start("manual")
    assert rec.active and tracker.snapshot().recording.state == "recording"
    rec.stop()


def test_recorder_write_error_on_close_still_finalises_the_catalog_row(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    """The disk fills up (another writer takes all room, the reserve's too) just as the
    summary is written at stop: the row is "error", the file ends at its last whole chunk
    (recovered at the next start)."""
    rec, tracker = _recorder(tmp_path, catalog, compute_summary=False)
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("manual")
    for i in range(100):
        feed.step(0.02, heartbeat=i % 10 == 0, **POSE)
    writer = rec._writer
    assert writer is not None
    disk = FullDisk(writer._file, writer._reserve_path, 10, stuck=True)
    writer._file = disk  # type: ignore[assignment]
    assert rec.stop() == flight_id
    assert catalog.get(flight_id).status == "error"
    assert tracker.snapshot().recording.state == "error"
    assert not writer.finalised and writer.error is not None


def test_recorder_write_error_at_the_end_record_catalogues_once(
    tmp_path: Path, catalog: Any, synthetic_feed: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The disk fills while stop() writes the flight_end record: one "error" update, one
    summary, one log line."""
    rec, tracker = _recorder(tmp_path, catalog, compute_summary=False)
    feed = synthetic_feed(tracker, rec)
    flight_id = rec.start("manual")
    for i in range(50):
        feed.step(0.02, heartbeat=i % 10 == 0, **POSE)
    updates: list[dict[str, Any]] = []
    real_update = catalog.update

    def counted(fid: str, **fields: Any) -> Any:
        updates.append(fields)
        return real_update(fid, **fields)

    monkeypatch.setattr(catalog, "update", counted)
    writer = rec._writer
    assert writer is not None
    writer._file = FullDisk(writer._file, writer._reserve_path, 0, stuck=True)  # type: ignore[assignment]
    assert rec.stop() == flight_id
    assert [u["status"] for u in updates] == ["error"]
    assert rec.error is not None and rec.error.flight_id == flight_id
