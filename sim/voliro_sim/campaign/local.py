"""Run a campaign's flights on local worker processes.

Each worker is its own one-process ``ProcessPoolExecutor`` (spawn context: a fresh
interpreter, no forked locks or JIT state). A worker that dies breaks only its own executor,
so exactly its flight is known to be lost: that flight is retried once on a new worker and
marked ``worker_died`` if it dies again; every other flight goes on. The driver writes each
row as it arrives (ResultStore.write), so an interrupted campaign keeps every finished flight.
"""

from __future__ import annotations

import multiprocessing
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from voliro_sim.campaign.flight import run_flight

RETRIES = 1  # a flight whose worker dies is flown once more (Ray: max_retries)
Row = dict[str, Any]


def _executor() -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))


class LocalWorkers:
    """``workers`` one-process executors, kept for several campaigns (a tuning's trials) so
    that each worker starts (and loads the compiled kernels) once."""

    def __init__(self, workers: int) -> None:
        self.slots = [_executor() for _ in range(max(1, workers))]

    def __enter__(self) -> LocalWorkers:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close(wait=exc[0] is None)

    def close(self, wait: bool = True) -> None:
        for ex in self.slots:
            ex.shutdown(wait=wait, cancel_futures=not wait)

    def run(self, portable_json: str, todo: list[int], on_row: Callable[[Row], None],
            on_tick: Callable[[int], None], died_row: Callable[[int, int, str], Row]) -> None:
        """Fly ``todo``; ``on_row`` gets every finished row (also the ``died_row(index,
        attempts, reason)`` of a flight lost twice), ``on_tick(running)`` is called about
        once a second and after every row."""
        slots = self.slots
        pending = deque(todo)
        idle = list(range(min(len(slots), len(todo))))
        running: dict[Future[Row], tuple[int, int]] = {}  # future -> (slot, flight index)
        deaths: dict[int, int] = {}
        while pending or running:
            while idle and pending:
                slot, index = idle.pop(), pending.popleft()
                try:
                    fut = slots[slot].submit(run_flight, portable_json, index)
                except BrokenProcessPool:  # its worker died while idle: no flight lost
                    slots[slot] = _executor()
                    fut = slots[slot].submit(run_flight, portable_json, index)
                running[fut] = (slot, index)
            finished, _ = wait(list(running), timeout=1.0, return_when=FIRST_COMPLETED)
            for fut in finished:
                slot, index = running.pop(fut)
                idle.append(slot)
                try:
                    row = fut.result()
                except BrokenProcessPool:
                    # The worker process died (killed, out of memory, a crash in native
                    # code): a fresh one takes this slot.
                    slots[slot].shutdown(wait=False, cancel_futures=True)
                    slots[slot] = _executor()
                    deaths[index] = deaths.get(index, 0) + 1
                    if deaths[index] <= RETRIES:
                        pending.appendleft(index)
                        continue
                    row = died_row(index, deaths[index], "the worker process died "
                                   f"{deaths[index]} times flying this flight")
                else:
                    row["attempts"] = deaths.get(index, 0) + 1
                on_row(row)
            on_tick(len(running))


def run_local(portable_json: str, todo: list[int], workers: int,
              on_row: Callable[[Row], None], on_tick: Callable[[int], None],
              died_row: Callable[[int, int, str], Row]) -> None:
    """Fly ``todo`` on ``workers`` new processes (LocalWorkers.run), reaped at the end."""
    with LocalWorkers(min(workers, len(todo))) as pool:
        pool.run(portable_json, todo, on_row, on_tick, died_row)
