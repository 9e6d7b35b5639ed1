"""Reports and analysis maps computed in a child process, away from the setpoint stream.

The trajectory executor streams setpoints from a thread of the ground-station process. A
report computed in another thread of that process held the GIL in long C calls (decoding and
decompressing the MCAP): the stream's period of 4 ms stretched to a p99 of 140-150 ms and a
maximum of 345-395 ms (benchmarks/bench_executor_under_report.py), which a vehicle that holds
setpoints as received (PX4) flies as jumps, and which is close to PX4's offboard-loss timeout.
In a child process the stream keeps its period.

One child, started on first use from a fork server (a fork of a single-threaded process, safe
from this threaded one, with the analysis modules preloaded so a new child starts at once). A
child that died (killed, out of memory) is replaced and the call tried once more; the child
exits by itself when the ground station dies.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import multiprocessing
import os
import threading
from collections.abc import Callable
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from voliro_gcs.lifetime import exit_with_parent

if TYPE_CHECKING:
    from voliro_core.model import VehicleModel

    from voliro_gcs.analysis.models import FlightReport

T = TypeVar("T")

PRELOADED_MODULES = [
    "voliro_gcs.analysis.report",
    "voliro_gcs.analysis.cache",
    "voliro_core.analysis",
]


class AnalysisWorkerError(RuntimeError):
    """The analysis process died twice on one call, or the worker is closed."""


def _context() -> multiprocessing.context.BaseContext:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOADED_MODULES)
    return ctx


class AnalysisWorker:
    """Runs picklable functions in one child process; thread-safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._pool: concurrent.futures.ProcessPoolExecutor | None = None
        self._closed = False

    def _executor(self) -> concurrent.futures.ProcessPoolExecutor:
        with self._lock:
            if self._closed:
                raise AnalysisWorkerError("the analysis worker is closed")
            if self._pool is None:
                self._pool = concurrent.futures.ProcessPoolExecutor(
                    max_workers=1,
                    mp_context=_context(),
                    initializer=_exit_with_parent,
                    initargs=(os.getpid(),),
                )
            return self._pool

    def _discard(self, pool: concurrent.futures.ProcessPoolExecutor) -> None:
        with self._lock:
            if self._pool is pool:
                self._pool = None
        pool.shutdown(wait=False, cancel_futures=True)

    def run(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in the child, blocking the calling thread until it returns."""
        for _attempt in (1, 2):
            pool = self._executor()
            try:
                future = pool.submit(fn, *args)
            except BrokenProcessPool:  # the child died before this call: replace it
                self._discard(pool)
                continue
            except RuntimeError:  # shut down since _executor(): closed, or replaced meanwhile
                if self._closed:
                    raise AnalysisWorkerError("the analysis worker is closed") from None
                continue
            try:
                return future.result()  # fn's own exceptions come out as raised
            except BrokenProcessPool:  # the child died during the call: replace it, try again
                self._discard(pool)
        raise AnalysisWorkerError("the analysis process died twice")

    async def run_async(self, fn: Callable[..., T], *args: Any) -> T:
        """``fn(*args)`` in the child, awaited without blocking the event loop."""
        return await asyncio.to_thread(self.run, fn, *args)

    def compute_report(self, path: Path, model: VehicleModel) -> FlightReport:
        """``analysis.compute_report`` in the child (ReportError comes back as raised)."""
        from voliro_gcs.analysis.report import compute_report

        return self.run(compute_report, path, model)

    def child_pids(self) -> list[int]:
        """Process ids of the running child (none before first use)."""
        with self._lock:
            return list(_processes(self._pool))

    def close(self) -> None:
        """Stop the child; a call still running in it is abandoned (the child is terminated,
        so shutting down never waits for a long report)."""
        with self._lock:
            self._closed = True
            pool, self._pool = self._pool, None
        if pool is not None:
            children = list(_processes(pool).values())
            pool.shutdown(wait=False, cancel_futures=True)
            for child in children:
                child.terminate()


def _exit_with_parent(parent_pid: int) -> None:
    """Child initializer: exit once the ground station is gone (``lifetime``)."""
    exit_with_parent(parent_pid)


def _processes(pool: concurrent.futures.ProcessPoolExecutor | None) -> dict[int, Any]:
    # ProcessPoolExecutor keeps its children in ``_processes`` (pid -> Process), CPython 3.8+
    return dict(getattr(pool, "_processes", None) or {})
