"""Cold start: how long `voliro-sim run` spends compiling its flight code before its MAVLink
links open (``voliro_sim.flight.warmup``), one JSON line.

Each figure comes from a fresh interpreter, so nothing is compiled in memory: first with an
empty numba cache (``NUMBA_CACHE_DIR`` a new directory: a fresh install), then again with the
cache that run filled (every later start). The baseline is that second figure, measured in the
same run. Issue 12's requirement is the design property (all compilation before the links
open, tested in tests/sim/test_cold_start.py); this measures what it costs at start-up.
Run: uv run python benchmarks/bench_cold_start.py
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

_CHILD = """
import json
from voliro_core.model import VehicleModel
from voliro_sim.flight import Simulator
from voliro_sim.flight.warmup import warm_up
model = VehicleModel.default()
w = warm_up(lambda: Simulator(model))
print(json.dumps({"seconds": w.seconds, "compiled": w.compiled, "loaded": w.loaded}))
"""


def _warm_up_in_fresh_process(cache_dir: str) -> dict[str, float]:
    env = dict(os.environ, NUMBA_CACHE_DIR=cache_dir)
    out = subprocess.run(
        [sys.executable, "-c", _CHILD], env=env, capture_output=True, text=True, check=True
    )
    result: dict[str, float] = json.loads(out.stdout.strip().splitlines()[-1])
    return result


def main() -> None:
    with tempfile.TemporaryDirectory(prefix="numba-cache-") as cache_dir:
        cold = _warm_up_in_fresh_process(cache_dir)
        warm = _warm_up_in_fresh_process(cache_dir)
    print(
        json.dumps(
            {
                "benchmark": "cold_start_compile",
                "compile_s": round(cold["seconds"], 3),
                "kernels_compiled": cold["compiled"],
                "baseline": "the same warm-up in a new process loading numba's cache",
                "baseline_s": round(warm["seconds"], 3),
                "baseline_kernels_loaded": warm["loaded"],
                "cpu_count": os.cpu_count(),
            }
        ),
        flush=True,
    )


if __name__ == "__main__":
    main()
