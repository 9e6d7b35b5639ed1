"""The sender's record of the setpoint stream, for benchmarks/bench_load.py.

Each setpoint sent appends two float64 to a file: the wall clock (CLOCK_REALTIME, s) right
after the send, and how late that was against the setpoint's deadline (s). Comparing its gaps
with the arrivals at the vehicle says whether jitter arises in the sender (waiting for the
CPU or the GIL) or on the way. Off unless ``Settings.setpoint_trace_path`` is set.
"""

from __future__ import annotations

import array
import time
from pathlib import Path

FLUSH_EVERY = 250  # records; about a second of the 250 Hz stream


class SendTrace:
    """Appends records to ``path``; one writer per process (the stream thread or process)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._pending = array.array("d")

    def sent(self, deadline_monotonic_s: float) -> None:
        wall_s, late_s = time.time(), time.monotonic() - deadline_monotonic_s
        self._pending.extend((wall_s, late_s))
        if len(self._pending) >= 2 * FLUSH_EVERY:
            self.flush()

    def flush(self) -> None:
        if self._pending:
            with self.path.open("ab") as f:
                self._pending.tofile(f)
            self._pending = array.array("d")


def read_trace(path: Path) -> tuple[list[float], list[float]]:
    """(wall clock of each send, its lateness), both in s, from a trace file."""
    data = array.array("d")
    if path.exists():
        data.frombytes(path.read_bytes()[: (path.stat().st_size // 16) * 16])
    return list(data[0::2]), list(data[1::2])
