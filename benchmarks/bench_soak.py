"""Soak benchmark: an hour of simulated flight at 10x real time with telemetry clients attached.

`voliro-sim run --speed 10` sends to `voliro-gcs serve` (its own process, 3D view on). After
take-off the ground station flies bench_load's loop trajectory again and again (the executor
streams on the wall clock, so at 10x the vehicle flies it ten times slower in its own time)
while a load generator in a process of its own keeps ``WS_CLIENTS`` telemetry clients at 20 Hz
and ``REST_PER_S`` ``/api/state`` requests per second. The ground station's resident set size
is sampled from /proc every ``SAMPLE_S``. At the end the vehicle lands and disarms, and the
flight's MCAP is read back.
Figures (JSON lines):
- RSS growth from the end of the warm-up (the first ``WARMUP_FRACTION`` of the run) to the end,
  % (target < 10 %); the series' first and peak values too;
- lost raw MAVLink messages in the MCAP (target 0): the simulator sends through a relay
  process (loadgen.SetpointRelay) that notes every frame it passes on; a frame passed on while
  a file was recording that is missing from its ``/mavlink/raw`` is lost. (The simulator's
  sequence numbers cannot tell: its two links share one counter, so the frames sent on the
  API link only are gaps on ours.)
``VOLIRO_SOAK_SIM_S`` sets the simulated duration (default 3600 s: 6 min of wall time).
"""

from __future__ import annotations

import os
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path
from typing import Any

import httpx
from bench_load import loop_csv
from loadgen import (
    AUTH,
    GcsProcess,
    LoadProcess,
    LoadSpec,
    SetpointRelay,
    emit,
    frame_keys,
    rss_kib,
)
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.sim_flight import Sim, command, take_off, upload
from _support.waiting import wait_for

SPEED = 10.0
SIM_S = float(os.environ.get("VOLIRO_SOAK_SIM_S", "3600"))
WALL_S = SIM_S / SPEED
WS_CLIENTS = 5
WS_RATE_HZ = 20.0
REST_PER_S = 5.0
SAMPLE_S = 2.0
WARMUP_FRACTION = 0.15
TRAJECTORY_S = 20.0  # wall time per loop
RAW_TOPIC = "/mavlink/raw"
TARGET_RSS_GROWTH_PCT = 10.0
# COM_OF_LOSS_T counts vehicle time: at 10x the wall-clock setpoint stream is ten times
# sparser to the vehicle, and its default 1 s would be 100 ms of wall time (one CPU hiccup
# of a busy machine, then failsafe, landing, disarm: the soak's flight over). 1 s of wall time.
OFFBOARD_LOSS_S = SPEED * 1.0


def lost_messages(paths: list[Path], relayed: list[int]) -> dict[str, Any]:
    """Frames the relay passed to the ground station while a file was recording (between its
    first and last raw frame) that the file lacks. Each file's raw frames are a subsequence
    of the relayed ones, in order (one loopback socket pair), so a walk over both counts them."""
    lost = recorded = unmatched = 0
    i = 0
    for path in paths:
        with path.open("rb") as f:
            keys = [
                k
                for _s, _c, message in make_reader(f).iter_messages(topics=[RAW_TOPIC])
                for k in frame_keys(message.data)
            ]
        recorded += len(keys)
        if not keys:
            continue
        try:
            i = relayed.index(keys[0], i)
        except ValueError:
            unmatched += len(keys)
            continue
        for j, key in enumerate(keys):
            while i < len(relayed) and relayed[i] != key:
                lost += 1
                i += 1
            if i == len(relayed):
                unmatched += len(keys) - j
                break
            i += 1
    return {"lost": lost, "recorded": recorded, "relayed": len(relayed), "unmatched": unmatched}


class RssSampler:
    def __init__(self, pid: int) -> None:
        self.pid = pid
        self.samples: list[tuple[float, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> RssSampler:
        self._thread.start()
        return self

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.wait(SAMPLE_S):
            self.samples.append((time.monotonic() - t0, rss_kib(self.pid)))

    def stop(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(10.0)


def fly_loops(c: httpx.Client, traj_id: str, until_s: float) -> Counter[str]:
    """Execute the trajectory again and again until ``until_s`` (monotonic); outcomes."""
    outcomes: Counter[str] = Counter()  # "state: message" of each run
    while time.monotonic() < until_s:
        r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
        if r.status_code != 200:
            outcomes[f"refused {r.status_code}"] += 1
            time.sleep(1.0)
            continue
        wait_for(
            lambda: c.get("/api/executor").json()["state"] != "running",
            TRAJECTORY_S + 60.0,
            "a loop's end",
        )
        status = c.get("/api/executor").json()
        outcomes[f"{status['state']}: {status['message']}"] += 1
    return outcomes


def main() -> int:
    workdir = Path(tempfile.mkdtemp(prefix="bench-soak-"))
    gcs = GcsProcess(workdir / "gcs")
    relay = SetpointRelay(gcs.link_port)  # here for its count of the frames it passes on
    sim = Sim(relay.port, workdir / "sim-logs")
    sim.cmd[sim.cmd.index("--speed") + 1] = f"{SPEED:g}"
    sim.start()
    sampler = RssSampler(gcs.pid)
    try:
        gcs.wait_up()
        gcs.wait_link()
        with gcs.client() as c:
            r = c.put("/api/params/COM_OF_LOSS_T", headers=AUTH, json={"value": OFFBOARD_LOSS_S})
            assert r.status_code == 200, r.text
            traj_id = upload(c, loop_csv(TRAJECTORY_S), name="soak-loop.csv")
            take_off(c)
            start = time.monotonic()
            vehicle_t0 = float(c.get("/api/state").json()["time_s"])
            load = LoadProcess(LoadSpec(gcs.url, WS_CLIENTS, WS_RATE_HZ, REST_PER_S, WALL_S))
            sampler.start()  # after the fork: the load generator is a copy of no thread
            outcomes = fly_loops(c, traj_id, start + WALL_S)
            vehicle_s = float(c.get("/api/state").json()["time_s"]) - vehicle_t0
            result = load.result()
            sampler.stop()
            command(c, "land")
            wait_for(lambda: c.get("/api/state").json()["landed"] is True, 60.0, "landing")
            if c.get("/api/state").json()["armed"]:
                command(c, "disarm", retry_s=10.0)
            wait_for(
                lambda: not c.get("/api/state").json()["recording"]["active"], 30.0, "record end"
            )
            flights = c.get("/api/flights").json()
    finally:
        sampler.stop()
        sim.stop()
        gcs.stop()
    relayed = relay.frames().tolist()
    relay.stop()
    warm = [kib for t, kib in sampler.samples if t >= WARMUP_FRACTION * WALL_S]
    growth = 100.0 * (warm[-1] - warm[0]) / warm[0]
    emit({
        "benchmark": "soak_rss_growth",
        "growth_pct": round(growth, 2),
        "rss_after_warmup_mib": round(warm[0] / 1024, 1),
        "rss_end_mib": round(warm[-1] / 1024, 1),
        "rss_first_mib": round(sampler.samples[0][1] / 1024, 1),
        "rss_peak_mib": round(max(k for _, k in sampler.samples) / 1024, 1),
        "sim_s": SIM_S, "speed": SPEED, "wall_s": round(WALL_S, 1),
        "vehicle_s_flown": round(vehicle_s, 1),  # the vehicle's own clock over the run
        "ws_clients": WS_CLIENTS, "ws_min_frames_per_s": round(min(result.frames_per_s()), 2),
        "rest_errors": result.rest_errors, "loops": dict(outcomes),
        "target_growth_pct_max": TARGET_RSS_GROWTH_PCT,
        "pass": growth < TARGET_RSS_GROWTH_PCT,
    })  # fmt: skip
    paths = sorted((workdir / "gcs" / "flights").glob("*.mcap"))
    raw = lost_messages(paths, relayed)
    emit({
        "benchmark": "soak_lost_raw_mavlink",
        **raw,
        "mcap_files": len(paths), "catalog_flights": len(flights),
        "target_lost": 0,
        "pass": raw["lost"] == 0 and raw["unmatched"] == 0,
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
