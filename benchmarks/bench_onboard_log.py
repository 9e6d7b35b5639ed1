"""Cost of the onboard ULog logger in the simulation loop, against the loop itself.

Prints one JSON object per line. The logger runs inside the endpoint's tick after every
control period, so its cost is compared with the baseline measured in this run on the same
machine: one ``Simulator.step_control_period`` (physics + estimator + controller). Snapshots
of a real flight (arm, take off to 1 m, hover) are recorded first; the logger then writes
them to a file over and over, and the median of every call is taken (robust to the other
processes on shared cores). Figures: the fast sample alone (IMU, rates, wrench
setpoints, motors: every ``FAST_LOG_PERIOD_S``), a fast + slow sample (every topic), and the
resulting share of the control loop at the default periods, counting a snapshot for every
fast sample (an upper bound: a stream due on the same tick shares it).
"""

from __future__ import annotations

import json
import math
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

from voliro_core.model import VehicleModel
from voliro_sim.flight import Simulator
from voliro_sim.mavlink.onboard_log import (
    DEFAULT_LOG_PERIOD_S,
    FAST_LOG_PERIOD_S,
    FlightLogger,
    LogStore,
    px4_info,
    vehicle_uuid,
)

N_SNAPSHOTS = 200
REPEATS = 15


def _per_call_s(fn: Any, items: list[Any], setup: Any = None) -> float:
    """Median time of one call over all calls of all repeats: robust to the preemptions of a
    shared machine (a few ms each, which would dominate a mean)."""
    times = []
    for _ in range(REPEATS):
        if setup is not None:
            setup()  # a new file: the logger's schedule starts again with the first snapshot
        for item in items:
            t0 = time.perf_counter()
            fn(item)
            times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    sim = Simulator(VehicleModel.default(), seed=1)
    assert sim.arm().accepted and sim.takeoff(1.0).accepted
    snaps = []
    step_s = []
    for _ in range(N_SNAPSHOTS):
        t0 = time.perf_counter()
        sim.step_control_period()
        step_s.append(time.perf_counter() - t0)
        snaps.append(sim.snapshot())
    step_best = _per_call_s(lambda _: sim.step_control_period(), list(range(N_SNAPSHOTS)))
    # The endpoint takes a snapshot on every tick the logger is due (streams may share it).
    snapshot_s = _per_call_s(lambda _: sim.snapshot(), list(range(N_SNAPSHOTS)))
    control_period_s = snaps[1].time_s - snaps[0].time_s

    with tempfile.TemporaryDirectory() as tmp:
        info = px4_info("0.0.0", "VOLIRO_SIM", vehicle_uuid(1))
        # Fast only: a slow period longer than the run, after the first (full) sample.
        fast = FlightLogger(LogStore(Path(tmp)), info, sim.params.as_dict, sim.model,
                            period_s=1e9)  # fmt: skip

        def start_fast() -> None:
            fast.start(snaps[0].boot_time_us)
            fast.sample(snaps[0])  # the first sample writes every topic

        fast_s = _per_call_s(fast.sample, snaps[1:], start_fast)
        fast.close()
        full = FlightLogger(LogStore(Path(tmp)), info, sim.params.as_dict, sim.model,
                            period_s=0.0, fast_period_s=0.0)  # fmt: skip
        full_s = _per_call_s(full.sample, snaps, lambda: full.start(snaps[0].boot_time_us))
        full.close()

    slow_s = full_s - fast_s
    # Per second of flight at the default periods, over the control loop's cost per second.
    # A period is up on the first control tick at or after it.
    def per_s(period_s: float) -> float:
        return 1.0 / (math.ceil(period_s / control_period_s - 1e-6) * control_period_s)

    fast_hz = per_s(FAST_LOG_PERIOD_S)
    logger_s_per_s = fast_hz * (fast_s + snapshot_s) + per_s(DEFAULT_LOG_PERIOD_S) * slow_s
    loop_s_per_s = step_best / control_period_s
    for name, value in (
        ("onboard_log_fast_sample_us", fast_s * 1e6),
        ("onboard_log_full_sample_us", full_s * 1e6),
        ("snapshot_us", snapshot_s * 1e6),
        ("baseline_control_step_us", step_best * 1e6),
    ):
        print(json.dumps({"benchmark": name, "value": round(value, 1), "unit": "us"}))
    print(json.dumps({
        "benchmark": "onboard_log_share_of_control_loop",
        "value": round(logger_s_per_s / loop_s_per_s, 3),
        "unit": "fraction",
        "baseline": "Simulator.step_control_period, this run",
    }))  # fmt: skip


if __name__ == "__main__":
    main()
