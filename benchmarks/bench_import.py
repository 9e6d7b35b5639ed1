"""ULog import benchmark: ``voliro-gcs import`` of a 30-minute real-sized PX4 log against
pyulog's bare parse of the same file, in the same run; peak memory of each.

The 30-minute log is real PX4 data made long: pyulog's test log ``sample_px4_events.ulg``
(PX4 v1.15 SITL, tests/data/px4) with every topic's samples repeated back to back, timestamps
shifted by the log's span each time, written with pyulog's own ``write_ulog`` (so the rates,
topic mix and message sizes are PX4's). Each measurement runs in a fresh process; its peak
RSS is that process's ``ru_maxrss`` (the long log is made in a child too: Linux hands a
parent's peak to its children).

Baseline: ``pyulog.ULog(path)`` (every topic parsed into numpy arrays, nothing converted).
Figure: the import (pyulog parse of the definitions, the streaming reader's two passes over
the data section with the MCAP conversion, the report, the catalog row) in s and as a ratio
of the baseline, and peak RSS of both (target: the import's peak bounded, independent of the
log's size: < 200 MB for the 30-minute log and not growing for the 60-minute one; time within
~2x the bare parse), plus the importer's reorder-window peak (samples). Prints one JSON
object per line.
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
stats = {}
import_ulog(Path(sys.argv[1]), data / "flights", catalog, VehicleModel.default(),
            report=compute_report, stats=stats)
print(stats["peak_buffered"])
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


# As under the API: the report in the analysis process (AnalysisWorker), so this process's
# peak is the conversion's alone.
_IMPORT_API = _IMPORT.replace(
    "report=compute_report, stats=stats)",
    "report=worker.compute_report, stats=stats)\nworker.close()",
).replace(
    "data = Path(sys.argv[2])",
    "data = Path(sys.argv[2])\nfrom voliro_gcs.analysis.worker import AnalysisWorker\n"
    "worker = AnalysisWorker()",
)

_PEAK = "\nimport resource\nprint(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"


def run_measured(code: str, *args: str) -> tuple[float, int, list[str]]:
    """(wall s, peak RSS bytes, the other output) of ``python -c code args`` in a fresh
    process (it prints its own ru_maxrss, KiB on Linux, last)."""
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", code + _PEAK, *args], check=True, capture_output=True, text=True
    )
    wall = time.perf_counter() - t0
    out = done.stdout.split()
    return wall, int(out[-1]) * 1024, out[:-1]


def measure(log: Path, tmp: Path, name: str) -> dict[str, object]:
    parse_s, parse_rss, _ = run_measured(_PARSE, str(log))
    import_s, import_rss, out = run_measured(_IMPORT, str(log), str(tmp / name))
    api_s, api_rss, _ = run_measured(_IMPORT_API, str(log), str(tmp / f"{name}_api"))
    return {
        "file_bytes": log.stat().st_size,
        "pyulog_parse_s": round(parse_s, 2),
        "import_s": round(import_s, 2),
        "ratio": round(import_s / parse_s, 2),
        "pyulog_parse_peak_rss_mb": round(parse_rss / 2**20, 1),
        "import_peak_rss_mb": round(import_rss / 2**20, 1),
        "import_window_peak_samples": int(out[-1]),
        # the report in the analysis process, as POST /api/flights/import runs it
        "import_report_in_worker_s": round(api_s, 2),
        "import_report_in_worker_peak_rss_mb": round(api_rss / 2**20, 1),
    }


def main() -> int:
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        small = measure(SOURCE, tmp, "small")
        print(json.dumps({"benchmark": "ulog_import_test_log", "log": SOURCE.name, **small}))
        for minutes in (30, 60):  # twice the size: the import's peak RSS must not grow
            long_log = tmp / f"long_{minutes}min.ulg"
            # in a child: a parent that held the long log would hand its peak RSS to every
            # later child (Linux keeps ru_maxrss across fork and exec)
            t0 = time.perf_counter()
            done = subprocess.run(
                [sys.executable, __file__, "--make", str(long_log), str(minutes * 60.0)],
                check=True,
                capture_output=True,
                text=True,
            )
            duration = float(done.stdout.split()[-1])
            made_s = time.perf_counter() - t0
            big = measure(long_log, tmp, f"long{minutes}")
            line = {"benchmark": f"ulog_import_{minutes}min", "log_s": round(duration, 1),
                    "make_log_s": round(made_s, 1), **big}  # fmt: skip
            print(json.dumps(line), flush=True)
            long_log.unlink()
    return 0


if __name__ == "__main__":
    if sys.argv[1:2] == ["--make"]:
        print(make_long_log(SOURCE, Path(sys.argv[2]), float(sys.argv[3])))
        sys.exit(0)
    sys.exit(main())
