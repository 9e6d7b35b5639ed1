"""Flight reports for the API: one computation per flight at a time, cached, with progress.

``ReportJobs.get`` answers from the disk cache (cache.py) when it is fresh, else computes the
report in the analysis process (worker.py) and caches it; requests for a flight whose report
is being made wait for that one computation. ``start`` begins it without waiting, for a client
that polls the progress (``GET /api/flights/{id}/report`` with ``Prefer: respond-async``).
"""

from __future__ import annotations

import asyncio
from pathlib import Path

from voliro_core.model import VehicleModel

from voliro_gcs.analysis.cache import ReportCache, cached_report
from voliro_gcs.analysis.worker import AnalysisWorker


class ReportJobs:
    """Reports of one data directory's flights; used from the event loop."""

    def __init__(self, worker: AnalysisWorker, cache_dir: Path, model: VehicleModel) -> None:
        self.worker = worker
        self.cache = ReportCache(cache_dir)
        self.model = model
        self._running: dict[str, asyncio.Task[bytes]] = {}
        # the error of a computation nobody awaited (started by poll), for the next poll
        self._failed: dict[str, BaseException] = {}

    def cached(self, flight_id: str, mcap_path: Path) -> bytes | None:
        """The fresh cached report's JSON, else None (reads a file: small, a few ms)."""
        return self.cache.load(flight_id, mcap_path, self.model)

    def start(self, flight_id: str, mcap_path: Path) -> asyncio.Task[bytes]:
        """The computation of the flight's report, started unless under way."""
        task = self._running.get(flight_id)
        if task is None:
            task = asyncio.ensure_future(
                self.worker.run_async(
                    cached_report, self.cache.dir, flight_id, mcap_path, self.model
                )
            )
            self._running[flight_id] = task
            task.add_done_callback(lambda t: self._done(flight_id, t))
        return task

    def _done(self, flight_id: str, task: asyncio.Task[bytes]) -> None:
        self._running.pop(flight_id, None)
        if not task.cancelled() and task.exception() is not None:
            self._failed[flight_id] = task.exception()  # type: ignore[assignment]

    async def poll(self, flight_id: str, mcap_path: Path) -> bytes | float:
        """The report's JSON when it is ready, else the fraction done of its computation
        (started if need be); raises what the last unawaited computation raised."""
        hit = await asyncio.to_thread(self.cached, flight_id, mcap_path)
        if hit is not None:
            return hit
        failed = self._failed.pop(flight_id, None)
        if failed is not None:
            raise failed
        task = self.start(flight_id, mcap_path)
        if task.done() and task.exception() is None:
            return task.result()
        return self.progress(flight_id)

    def running(self, flight_id: str) -> bool:
        return flight_id in self._running

    def progress(self, flight_id: str) -> float:
        """The fraction done of a report being made (0 until the analysis process starts)."""
        return self.cache.progress(flight_id) or 0.0

    async def get(self, flight_id: str, mcap_path: Path) -> bytes:
        """The report's JSON, waiting for it to be computed if need be. ReportError for an
        unreadable recording, AnalysisWorkerError when the analysis process failed."""
        hit = await asyncio.to_thread(self.cached, flight_id, mcap_path)
        if hit is not None:
            return hit
        self._failed.pop(flight_id, None)  # this call gets the error of its own computation
        # shield: a client that goes away does not cancel the computation others wait for
        return await asyncio.shield(self.start(flight_id, mcap_path))

    def forget(self, flight_id: str) -> None:
        """Drop the flight's cached report (the flight was deleted)."""
        self._failed.pop(flight_id, None)
        self.cache.forget(flight_id)
