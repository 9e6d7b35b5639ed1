"""A real-time flight through the ground station against the headless simulator, one JSON line
per case.

The e2e trajectory (tests/_support/sim_flight.py) flown by `voliro-sim run` at 1x real time,
commanded through the ground station's API in this process (upload, take off, execute, land),
scored by the flight's report; the baseline is `voliro-sim fly` of the same trajectory,
measured in the same run. Cases: "idle" (nothing else in the process) and "gil-contention"
(two pure-Python busy threads next to the executor, as a busy WebSocket or a report in a
thread would be). Figure: the report's tracking errors (position on the estimate, attitude on
the simulator's ground truth) against fly's like for like, as ratios. Target: each within 20 %
of fly (the issue's acceptance). Measured 2026-12-13 over 5 runs, 2 with both cores saturated
by other processes: attitude RMS and max within 4 %, position RMS within 1 %, position max
-3..-9 % of fly; with the busy threads within 4-7 %. 2026-12-17, with other test runs on
both cores (load 3-7): 3.8-7.0 cm / 1.8-3.4 deg max idle, 25-64 cm / 17-40 deg with the busy
threads (fly 1.7 cm / 0.77 deg), on the code before and after the core split alike.
Run: uv run python benchmarks/bench_e2e_vs_fly.py   (about 3 minutes)
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.sim_flight import (
    FLY_KEY,
    TRACKING_KEYS,
    TRAJECTORY_CSV,
    TRAJECTORY_NAME,
    fly_and_report,
    fly_reference,
    gil_contention,
    sim_and_gcs,
)

TARGET_REL = 0.20
# The paper's bounds (docs/paper-reproduction.md), reported for the real-time flight too: the
# headless flights meet them in tests/sim/test_paper_experiments.py.
PAPER_BOUNDS = {"pos_err_max_m": 0.05, "att_err_max_deg": 4.0}
CASES = {"idle": 0, "gil-contention": 2}  # case -> busy threads


def main() -> int:
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        traj_path = work / f"{TRAJECTORY_NAME}.csv"
        traj_path.write_text(TRAJECTORY_CSV)
        fly = fly_reference(traj_path)
        baseline = {k: fly[FLY_KEY[k]] for k in TRACKING_KEYS}
        for case, threads in CASES.items():
            with sim_and_gcs(work / case) as (gcs, _sim), gil_contention(threads):
                metrics = fly_and_report(gcs)["metrics"]
            figure = {k: metrics[k] for k in TRACKING_KEYS}
            ratio = {k: round(figure[k] / baseline[k], 3) for k in TRACKING_KEYS}
            print(
                json.dumps(
                    {
                        "benchmark": "e2e_vs_fly",
                        "case": case,
                        "busy_threads": threads,
                        "report": figure,
                        "baseline_fly": baseline,
                        "ratio": ratio,
                        "target_rel_max": TARGET_REL,
                        "met": all(abs(r - 1.0) <= TARGET_REL for r in ratio.values()),
                        "paper_bounds": PAPER_BOUNDS,
                        "within_paper_bounds": all(
                            figure[k] < bound for k, bound in PAPER_BOUNDS.items()
                        ),
                    }
                ),
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
