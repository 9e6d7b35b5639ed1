"""Setpoint stream period while a report is computed: in a thread vs in the analysis process.

The trajectory executor streams setpoints at 250 Hz from a thread of the ground-station
process (``TrajectoryExecutor._stream_blocking``, the real loop, sending to a port that only
notes the time). Meanwhile the report of a 10-minute flight (bench_report's recording) is
computed three ways, each for the report's duration:
- nothing (the baseline: the stream alone, same machine, same run),
- ``compute_report`` in another thread of the process (how the API computed reports before),
- ``AnalysisWorker.compute_report`` (the app's way: a child process).
And for 5 s with two pure-Python busy threads in the process (any GIL-hungry work), at
Python's default GIL switch interval (5 ms) and at the app's (``app.GIL_SWITCH_INTERVAL_S``).
Figure: the gaps between consecutive setpoints, p50 / p99 / max (ms). Target: with the
worker, and with busy threads at the app's interval, p99 within 2 periods (8 ms) of the
schedule; a gap of 100 ms is what the simulator bridges and a tenth of PX4's offboard-loss
timeout.
"""

from __future__ import annotations

import json
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from bench_report import record_flight
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_gcs.analysis import compute_report
from voliro_gcs.analysis.worker import AnalysisWorker
from voliro_gcs.app import GIL_SWITCH_INTERVAL_S
from voliro_gcs.trajectories import TrajectoryExecutor

RATE_HZ = 250.0
BUSY_S = 5.0
TARGET_P99_MS = 2 * 1000.0 / RATE_HZ


class TimingPort:
    """The executor's vehicle port, noting when each setpoint is sent."""

    def __init__(self) -> None:
        self.sent_at: list[float] = []

    def send_setpoint(self, setpoint: Setpoint, sampled_at_s: float) -> None:
        self.sent_at.append(time.monotonic())

    def link_connected(self) -> bool:
        return True

    def in_offboard(self) -> bool:
        return True

    def mode(self) -> str | None:
        return "OFFBOARD"

    def pose(self) -> Any:
        return None

    async def request_offboard(self) -> Any:
        raise NotImplementedError

    async def request_hold(self) -> Any:
        raise NotImplementedError


def stream_gaps_ms(work: Any) -> tuple[np.ndarray, float]:
    """Gaps of the 250 Hz stream while ``work()`` runs; and how long it ran (s)."""
    port = TimingPort()
    executor = TrajectoryExecutor(port, rate_hz=RATE_HZ)
    hold = Setpoint.hold(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
    done = threading.Event()
    stream = threading.Thread(
        target=executor._stream_blocking, args=(lambda _t: hold, lambda _t: done.is_set())
    )
    stream.start()
    time.sleep(0.2)
    t0 = time.monotonic()
    work()
    work_s = time.monotonic() - t0
    done.set()
    stream.join()
    sent = np.asarray(port.sent_at)
    sent = sent[sent >= t0]
    return np.diff(sent) * 1000.0, work_s


def busy_threads(seconds: float, switch_interval_s: float, threads: int = 2) -> None:
    """``threads`` pure-Python busy loops for ``seconds`` at the given GIL switch interval."""
    before = sys.getswitchinterval()
    sys.setswitchinterval(switch_interval_s)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            sum(range(20_000))

    workers = [threading.Thread(target=spin) for _ in range(threads)]
    for w in workers:
        w.start()
    time.sleep(seconds)
    stop.set()
    for w in workers:
        w.join()
    sys.setswitchinterval(before)


def summary(gaps_ms: np.ndarray) -> dict[str, float]:
    return {
        "p50_ms": round(float(np.percentile(gaps_ms, 50)), 2),
        "p99_ms": round(float(np.percentile(gaps_ms, 99)), 2),
        "max_ms": round(float(gaps_ms.max()), 2),
    }


def main() -> int:
    model = VehicleModel.default()
    worker = AnalysisWorker()
    with tempfile.TemporaryDirectory() as d:
        path = record_flight(model, Path(d))
        worker.compute_report(path, model)  # the child started and warm, as in a running app

        def in_thread() -> None:
            t = threading.Thread(target=compute_report, args=(path, model))
            t.start()
            t.join()

        thread_gaps, report_s = stream_gaps_ms(in_thread)
        worker_gaps, worker_s = stream_gaps_ms(lambda: worker.compute_report(path, model))
        idle_gaps, _ = stream_gaps_ms(lambda: time.sleep(report_s))
    worker.close()
    default_switch_s = sys.getswitchinterval()
    busy_default, _ = stream_gaps_ms(lambda: busy_threads(BUSY_S, default_switch_s))
    busy_app, _ = stream_gaps_ms(lambda: busy_threads(BUSY_S, GIL_SWITCH_INTERVAL_S))
    with_worker = summary(worker_gaps)
    with_busy = summary(busy_app)
    print(
        json.dumps(
            {
                "benchmark": "executor_stream_during_report",
                "rate_hz": RATE_HZ,
                "report_s_thread": round(report_s, 2),
                "report_s_worker": round(worker_s, 2),
                "worker": with_worker,
                "thread": summary(thread_gaps),
                "baseline_idle": summary(idle_gaps),
                f"busy_threads_switch_{default_switch_s * 1e3:g}ms": summary(busy_default),
                f"busy_threads_switch_{GIL_SWITCH_INTERVAL_S * 1e3:g}ms": with_busy,
                "target_p99_ms_max": TARGET_P99_MS,
                "pass": max(with_worker["p99_ms"], with_busy["p99_ms"]) <= TARGET_P99_MS,
            }
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
