"""Report benchmark: ``compute_report`` on a 10-minute flight against iterating the same MCAP.

The flight is synthetic but shaped like a real one: the simulator's telemetry mix at its
rates (pose, targets, TILT/WRENCH, 12 ESCs, actuator outputs, battery, heartbeat; a slow
yawing circle with moving arms and varying rotor speeds), written by the ground station's
``FlightRecorder`` (raw MAVLink + typed topics, zstd chunks), 10 minutes of 50 Hz telemetry.

Baseline, measured in the same run on the same file: bare Python iteration over every
message with the mcap reader, decoding each JSON message (``json.loads``; the raw MAVLink
channels are bytes already). Figures:
- cold: ``analysis.cache.cached_report`` with an empty cache (the channels through the MCAP
  index, msgspec decoding, the report, the cache entry written): target <= 2 s and at least 3x
  faster than the baseline;
- cached: ``ReportCache.load`` (what the API does first): target <= 100 ms.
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
from voliro_gcs.analysis.cache import ReportCache, cached_report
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
    """Every message through the mcap reader, JSON ones decoded: the bare-Python baseline."""
    n = 0
    loads = json.loads
    with open(path, "rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.message_encoding == "json":
                loads(message.data)
            n += 1
    return n


def main() -> int:
    model = VehicleModel.default()
    with tempfile.TemporaryDirectory() as d:
        t0 = time.perf_counter()
        path = record_flight(model, Path(d))
        record_s = time.perf_counter() - t0
        cache_dir = Path(d) / "reports"
        base_times: list[float] = []
        cold_times: list[float] = []
        hit_times: list[float] = []
        n_messages = 0
        report: Any = None
        for i in range(REPEATS):  # alternate, so machine load hits both alike
            t0 = time.perf_counter()
            n_messages = iterate(path)
            base_times.append(time.perf_counter() - t0)
            ReportCache(cache_dir).forget(f"bench{i}")
            t0 = time.perf_counter()
            data = cached_report(cache_dir, f"bench{i}", path, model)
            cold_times.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            hit = ReportCache(cache_dir).load(f"bench{i}", path, model)
            hit_times.append(time.perf_counter() - t0)
            assert hit == data
            report = json.loads(data)
        base = statistics.median(base_times)
        cold = statistics.median(cold_times)
        cached = statistics.median(hit_times)
        print(
            json.dumps(
                {
                    "benchmark": "report_10min_flight",
                    "flight_s": report["duration_s"],
                    "messages": n_messages,
                    "file_bytes": path.stat().st_size,
                    "record_s": round(record_s, 2),
                    "report_cold_s": round(cold, 3),
                    "report_cached_s": round(cached, 4),
                    "baseline_iterate_decode_s": round(base, 3),
                    "speedup_vs_baseline": round(base / cold, 2),
                    "target_cold_s_max": 2.0,
                    "target_speedup_min": 3.0,
                    "target_cached_s_max": 0.1,
                    "pass": cold <= 2.0 and base / cold >= 3.0 and cached <= 0.1,
                    "pos_err_rms_m": report["metrics"]["pos_err_rms_m"],
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
