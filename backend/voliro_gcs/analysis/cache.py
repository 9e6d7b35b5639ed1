"""Flight reports cached on disk, one JSON file per flight, and the progress of one being made.

``<cache_dir>/<flight_id>.json`` holds ``{"key": ..., "report": <FlightReport JSON>}``. The key
is the recording's size and modification time (ns), a hash of the vehicle config and of the
report's JSON schema: a rewritten or recovered file, another vehicle config or a report model
with other fields makes the entry stale, and it is recomputed. Entries are written to a
temporary name and renamed (``os.replace``), so a crash leaves the old entry or none, never a
half-written one. ``<flight_id>.progress`` holds the fraction done while a report is made
(written by the analysis process, read by the API: ``GET /api/flights/{id}/report`` with
``Prefer: respond-async``, docs/api.md).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel

from voliro_gcs.analysis.models import FlightReport

CACHE_SUFFIX = ".json"
PROGRESS_SUFFIX = ".progress"
PROGRESS_PERIOD_S = 0.1  # at most this often a progress file is rewritten
_SAFE_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


def _schema_hash() -> str:
    schema = json.dumps(FlightReport.model_json_schema(), sort_keys=True)
    return hashlib.sha256(schema.encode()).hexdigest()[:16]


_SCHEMA_HASH = _schema_hash()


def cache_key(mcap_path: Path, model: VehicleModel) -> dict[str, Any]:
    """What the cached report depends on (OSError when the recording is gone)."""
    st = mcap_path.stat()
    config = hashlib.sha256(repr(model.params).encode()).hexdigest()[:16]
    return {
        "size": st.st_size,
        "mtime_ns": st.st_mtime_ns,
        "config": config,
        "schema": _SCHEMA_HASH,
    }


def _atomic_write(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


class ReportCache:
    """The cache directory of one data directory; safe across processes (atomic renames)."""

    def __init__(self, cache_dir: Path) -> None:
        self.dir = cache_dir

    def _path(self, flight_id: str, suffix: str) -> Path:
        if not _SAFE_ID.match(flight_id):
            raise ValueError(f"not a flight id: {flight_id!r}")
        return self.dir / f"{flight_id}{suffix}"

    def load(self, flight_id: str, mcap_path: Path, model: VehicleModel) -> bytes | None:
        """The cached report's JSON, None when there is none or it is stale."""
        try:
            raw = self._path(flight_id, CACHE_SUFFIX).read_bytes()
            key = cache_key(mcap_path, model)
        except OSError:
            return None
        # The entry's head is its key (store() writes it first): checked without parsing
        # the whole report.
        head = b'{"key":' + json.dumps(key, sort_keys=True, separators=(",", ":")).encode()
        if not raw.startswith(head + b',"report":') or not raw.endswith(b"}"):
            return None
        return raw[len(head) + len(b',"report":') : -1]

    def store(self, flight_id: str, key: dict[str, Any], report_json: bytes) -> None:
        """Write the report's JSON under ``key`` (taken before the report was computed, so a
        file changed meanwhile leaves a stale entry rather than a wrong one)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        head = json.dumps(key, sort_keys=True, separators=(",", ":")).encode()
        _atomic_write(
            self._path(flight_id, CACHE_SUFFIX),
            b'{"key":' + head + b',"report":' + report_json + b"}",
        )

    def forget(self, flight_id: str) -> None:
        """Remove the flight's entry and progress (the flight was deleted)."""
        for suffix in (CACHE_SUFFIX, PROGRESS_SUFFIX):
            with contextlib.suppress(FileNotFoundError):
                self._path(flight_id, suffix).unlink()

    def progress(self, flight_id: str) -> float | None:
        """The fraction done of the report being made, None when none is under way."""
        try:
            return float(self._path(flight_id, PROGRESS_SUFFIX).read_text())
        except (OSError, ValueError):
            return None

    def progress_writer(self, flight_id: str) -> Callable[[float], None]:
        """A ``progress(fraction)`` callback that writes the progress file, throttled."""
        path = self._path(flight_id, PROGRESS_SUFFIX)
        self.dir.mkdir(parents=True, exist_ok=True)
        last = [0.0]

        def write(fraction: float) -> None:
            now = time.monotonic()
            if now - last[0] >= PROGRESS_PERIOD_S or fraction >= 1.0:
                last[0] = now
                _atomic_write(path, f"{min(1.0, max(0.0, fraction)):.3f}".encode())

        write(0.0)
        return write

    def clear_progress(self, flight_id: str) -> None:
        with contextlib.suppress(FileNotFoundError):
            self._path(flight_id, PROGRESS_SUFFIX).unlink()


def cached_report(cache_dir: Path, flight_id: str, mcap_path: Path, model: VehicleModel) -> bytes:
    """The flight's report as JSON: from the cache, else computed (with progress) and cached.
    Runs in the analysis process (worker.py); ReportError for an unreadable recording."""
    from voliro_gcs.analysis.report import compute_report

    cache = ReportCache(cache_dir)
    hit = cache.load(flight_id, mcap_path, model)
    if hit is not None:
        return hit
    key = cache_key(mcap_path, model)
    try:
        report = compute_report(mcap_path, model, cache.progress_writer(flight_id))
        data = report.model_dump_json().encode()
        cache.store(flight_id, key, data)
    finally:
        cache.clear_progress(flight_id)
    return data
