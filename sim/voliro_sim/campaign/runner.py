"""Run a campaign: the flights not yet in the results directory, locally or on Ray, with a
progress line (done / running / failed, ETA) on stderr."""

from __future__ import annotations

import json
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from voliro_sim.campaign.local import LocalWorkers
from voliro_sim.campaign.sampling import flight_count, flight_inputs
from voliro_sim.campaign.spec import LoadedSpec
from voliro_sim.campaign.store import ResultStore

FAILED = ("error", "worker_died")  # the flight produced no metrics (crashes are results)


@dataclass
class Progress:
    total: int
    skipped: int  # already in the results directory
    stream: TextIO = field(default_factory=lambda: sys.stderr)
    done: int = 0
    failed: int = 0
    running: int = 0
    t0: float = field(default_factory=time.monotonic)
    _last: float = 0.0

    def row(self, row: dict[str, Any]) -> None:
        self.done += 1
        self.running = max(0, self.running - 1)
        if row.get("status") in FAILED:
            self.failed += 1
        self.show(force=True)

    def tick(self, running: int) -> None:
        self.running = running
        self.show()

    def show(self, force: bool = False, end: str = "") -> None:
        now = time.monotonic()
        if not force and now - self._last < 1.0:
            return
        self._last = now
        todo = self.total - self.skipped
        eta = "--"
        if self.done:
            left = (now - self.t0) / self.done * (todo - self.done)
            eta = time.strftime("%H:%M:%S", time.gmtime(left))
        text = (f"campaign: {self.skipped + self.done}/{self.total} done, {self.running} "
                f"running, {self.failed} failed, ETA {eta}")
        if self.stream.isatty():
            print(f"\r{text}\x1b[K", end=end, file=self.stream, flush=True)
        else:
            print(text, file=self.stream, flush=True)


def run_campaign(loaded: LoadedSpec, out_dir: Path, workers: int = 1,
                 ray_address: str | None = None, stream: TextIO | None = None,
                 pool: LocalWorkers | None = None) -> Progress:
    """Fly every flight that ``out_dir`` does not have yet; the final progress counts.
    ``pool``: local workers kept by the caller (else new ones, or Ray's)."""
    if loaded.spec.tune is not None:
        raise ValueError("a spec with a tune section is a study: campaign.tuning.run_tuning")
    store = ResultStore(out_dir, loaded)
    store.open()
    total = flight_count(loaded)
    done = store.done()
    todo = [i for i in range(total) if i not in done]
    progress = Progress(total, len(done), stream if stream is not None else sys.stderr)
    progress.show(force=True)
    portable = json.dumps(loaded.to_portable(), sort_keys=True)

    def on_row(row: dict[str, Any]) -> None:
        store.write(row)
        progress.row(row)

    def died_row(index: int, attempts: int, reason: str) -> dict[str, Any]:
        return {**flight_inputs(loaded, index).as_row(), "spec_hash": loaded.hash,
                "status": "worker_died", "failure": reason, "attempts": attempts,
                "finished_at": time.time()}

    if todo:
        if ray_address:
            from voliro_sim.campaign.ray_exec import run_ray
            run_ray(ray_address, portable, todo, on_row, progress.tick, died_row)
        elif pool is not None:
            pool.run(portable, todo, on_row, progress.tick, died_row)
        else:
            from voliro_sim.campaign.local import run_local
            run_local(portable, todo, workers, on_row, progress.tick, died_row)
    progress.running = 0
    progress.show(force=True, end="\n")
    return progress
