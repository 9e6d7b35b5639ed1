"""ULog import benchmark: ``voliro-gcs import`` of a 30-minute real-sized PX4 log against
pyulog's bare parse of the same file, in the same run; peak memory of each.

The 30-minute log is real PX4 data made long: pyulog's test log ``sample_px4_events.ulg``
(PX4 v1.15 SITL, tests/data/px4) with every topic's samples repeated back to back, timestamps
shifted by the log's span each time, written with pyulog's own ``write_ulog`` (so the rates,
topic mix and message sizes are PX4's). Each measurement runs in a fresh process; its peak
RSS is that process's ``ru_maxrss`` (the long log is made in a child too: Linux hands a
parent's peak to its children).

Baseline: ``pyulog.ULog(path)`` (every topic parsed into numpy arrays, nothing converted).
Figure: the import (header and framing checks, pyulog parse of the mapped topics, MCAP
conversion, the report, the catalog row) in s and as a ratio of the baseline, and peak RSS
of both (target: the import's peak at most the bare parse's plus a constant, not a multiple
of the file). Prints one JSON object per line.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "tests" / "data" / "px4" / "sample_px4_events.ulg"
TARGET_S = 30 * 60.0

_PARSE = "import sys\nfrom pyulog import ULog\nULog(sys.argv[1])"
_IMPORT = """
import sys
from pathlib import Path
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.imports import import_ulog
data = Path(sys.argv[2])
catalog = FlightCatalog(f"sqlite:///{data / 'catalog.sqlite'}", root=data)
import_ulog(Path(sys.argv[1]), data / "flights", catalog, VehicleModel.default(),
            report=compute_report)
"""


def make_long_log(src: Path, dst: Path, target_s: float) -> float:
    """``src`` repeated to ``target_s``; the new log's duration in s."""
    from pyulog import ULog

    ulog = ULog(str(src))
    span_us = ulog.last_timestamp - ulog.start_timestamp + 1
    reps = max(1, int(np.ceil(target_s * 1e6 / span_us)))
    for d in ulog.data_list:
        t = d.data["timestamp"]
        shifts = np.repeat(np.arange(reps, dtype=np.uint64) * np.uint64(span_us), len(t))
        for name, values in list(d.data.items()):
            d.data[name] = np.tile(values, reps)
        d.data["timestamp"] = np.tile(t, reps) + shifts.astype(t.dtype)
    ulog.write_ulog(str(dst))
    return reps * span_us * 1e-6


_PEAK = "\nimport resource\nprint(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"


def run_measured(code: str, *args: str) -> tuple[float, int]:
    """(wall s, peak RSS bytes) of ``python -c code args`` in a fresh process (it prints its
    own ru_maxrss, KiB on Linux, last)."""
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", code + _PEAK, *args], check=True, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    return wall, int(done.stdout.split()[-1]) * 1024


def measure(log: Path, tmp: Path, name: str) -> dict[str, object]:
    parse_s, parse_rss = run_measured(_PARSE, str(log))
    import_s, import_rss = run_measured(_IMPORT, str(log), str(tmp / name))
    return {
        "file_bytes": log.stat().st_size,
        "pyulog_parse_s": round(parse_s, 2),
        "import_s": round(import_s, 2),
        "ratio": round(import_s / parse_s, 2),
        "pyulog_parse_peak_rss_mb": round(parse_rss / 2**20, 1),
        "import_peak_rss_mb": round(import_rss / 2**20, 1),
    }


def main() -> int:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        small = measure(SOURCE, tmp, "small")
        print(json.dumps({"benchmark": "ulog_import_test_log", "log": SOURCE.name, **small}))
        long_log = tmp / "long_30min.ulg"
        # in a child: a parent that held the long log would hand its peak RSS to every later
        # child (Linux keeps ru_maxrss across fork and exec)
        t0 = time.perf_counter()
        done = subprocess.run(
            [sys.executable, __file__, "--make", str(long_log)],
            check=True,
            capture_output=True,
            text=True,
        )
        duration = float(done.stdout.split()[-1])
        made_s = time.perf_counter() - t0
        big = measure(long_log, tmp, "long")
        print(
            json.dumps(
                {
                    "benchmark": "ulog_import_30min",
                    "log_s": round(duration, 1),
                    "make_log_s": round(made_s, 1),
                    **big,
                }
            ),
            flush=True,
        )
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--make"]:
        print(make_long_log(SOURCE, Path(sys.argv[2]), TARGET_S))
        sys.exit(0)
    sys.exit(main())
