"""Report benchmark: ``compute_report`` on a 10-minute flight against iterating the same MCAP.

The flight is synthetic but shaped like a real one: the simulator's telemetry mix at its
rates (pose, targets, TILT/WRENCH, 12 ESCs, actuator outputs, battery, heartbeat; a slow
yawing circle with moving arms and varying rotor speeds), written by the ground station's
``FlightRecorder`` (raw MAVLink + typed topics, zstd chunks), 10 minutes of 50 Hz telemetry.

Baseline, measured in the same run on the same file: merely iterating every message with the
mcap reader (``make_reader(f).iter_messages()``, nothing decoded). Target: report <= 2x that.
Prints one JSON object per line.
"""

from __future__ import annotations

import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from bench_ingest import sim_like_stream
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.link.dialect import make_mav
from voliro_gcs.recorder import FlightRecorder
from voliro_gcs.state import VehicleStateTracker

FLIGHT_S = 600.0
RATE_HZ = 50.0
REPEATS = 3


def record_flight(model: VehicleModel, tmp: Path) -> Path:
    catalog = FlightCatalog(f"sqlite:///{tmp / 'catalog.sqlite'}")
    recorder = FlightRecorder(tmp / "flights", catalog, model, compute_summary=False)
    tracker = VehicleStateTracker(model)
    recorder.tracker = tracker
    flight_id = recorder.start("bench")
    dec = make_mav(None, 255, 190)
    t_ns = time.monotonic_ns()
    # one tick of 50 Hz telemetry per frame group; log times follow the vehicle's rate
    frames_per_s = len(sim_like_stream(1.0))
    dt_ns = int(1e9 / frames_per_s)
    chunk_s = 60.0
    for _ in range(int(FLIGHT_S / chunk_s)):
        for data in sim_like_stream(chunk_s, RATE_HZ):
            for msg in dec.parse_buffer(data) or ():
                tracker.apply(msg)
                recorder.on_message(msg, t_ns)
            t_ns += dt_ns
    recorder.stop()
    catalog.close()
    return recorder.path_of(flight_id)


def iterate(path: Path) -> int:
    with open(path, "rb") as f:
        return sum(1 for _ in make_reader(f).iter_messages())


def main() -> int:
    model = VehicleModel.default()
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        path = record_flight(model, Path(d))
        record_s = time.perf_counter() - t0
        base_times: list[float] = []
        report_times: list[float] = []
        n_messages = 0
        report: Any = None
        for _ in range(REPEATS):  # alternate, so machine load hits both alike
            t0 = time.perf_counter()
            n_messages = iterate(path)
            base_times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            report = compute_report(path, model)
            report_times.append(time.perf_counter() - t0)
        base = statistics.median(base_times)
        rep = statistics.median(report_times)
        print(
            json.dumps(
                {
                    "benchmark": "report_10min_flight",
                    "flight_s": report.duration_s,
                    "messages": n_messages,
                    "file_bytes": path.stat().st_size,
                    "record_s": round(record_s, 2),
                    "report_s": round(rep, 3),
                    "baseline_iterate_s": round(base, 3),
                    "ratio": round(rep / base, 3),
                    "target_ratio_max": 2.0,
                    "pass": rep / base <= 2.0,
                    "pos_err_rms_m": report.metrics.pos_err_rms_m,
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
