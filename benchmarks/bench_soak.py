"""Soak benchmark: an hour of simulated flight at 10x real time with telemetry clients attached.

`voliro-sim run --speed 10` sends to `voliro-gcs serve` (its own process, 3D view on). After
take-off the ground station flies bench_load's loop trajectory again and again (the executor
streams on the wall clock, so at 10x the vehicle flies it ten times slower in its own time)
while a load generator in a process of its own keeps ``WS_CLIENTS`` telemetry clients at 20 Hz
and ``REST_PER_S`` ``/api/state`` requests per second. The ground station's resident set size
is sampled from /proc every ``SAMPLE_S``. At the end the vehicle lands and disarms, and the
flight's MCAP is read back.

The run lasts until the *vehicle's* clock has advanced ``SIM_S`` (the simulator paces itself at
up to 10x and falls behind when the machine cannot keep up: 9.96x on this idle 2-core machine
in the 2026-12-18 08:36 full run, ~1.6x under other work), at most ``WALL_MAX_S`` of wall time;
the JSON says how far it got, at what speed, and each process's CPU per second of vehicle time
(docs/ground-station.md: where it goes). The hour cannot be flown on the VoliroX's own battery
(2 x 3800 mAh: BAT_LOW_THR after ~1,070 s of these loops, BAT_CRIT_THR's failsafe landing after
~1,160 s, which ended the 2026-12-18 run's flying after 9 loops), so the simulator flies
``soak_vehicle_toml``: the same vehicle with ``BATTERY_SCALE`` x the capacity per pack (PX4's
SITL battery never empties for the same reason: SIM_BAT_MIN_PCT, 50 %, battery_simulator).
Failsafes that still happen (a starved simulator's link loss, an offboard-loss hold) are
recovered from as an operator would (``recover``: hold if airborne outside HOLD, take off again
once landed), each recovery counted in the JSON.
Figures (JSON lines):
- RSS growth from the end of the warm-up (the first ``WARMUP_FRACTION`` of the run) to the end,
  % (target < 10 %); the series' first and peak values too;
- lost raw MAVLink messages in the MCAP (target 0), counted from the vehicle's sequence
  numbers as a ground station counts loss (``lost_messages``). The simulator sends straight to
  the ground station: a relay process that noted every frame (the first version) took a fifth
  of a core at 7x, on a machine the soak already fills.
``VOLIRO_SOAK_SIM_S`` sets the simulated duration (default 3600 s: 6 min of wall time at 10x).
"""

from __future__ import annotations

import math
import os
import re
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
    cpu_s,
    emit,
    rss_kib,
)
from mcap.reader import make_reader
from voliro_core.mavlink.dialect import voliro as mavlink

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.sim_flight import Sim, command, state, take_off, upload
from _support.waiting import wait_for
from voliro_core.model.params import DEFAULT_CONFIG_PATH

SPEED = 10.0
SIM_S = float(os.environ.get("VOLIRO_SOAK_SIM_S", "3600"))
WALL_S = SIM_S / SPEED  # at the nominal speed
WALL_MAX_S = float(os.environ.get("VOLIRO_SOAK_WALL_MAX_S", str(2.5 * WALL_S)))
WS_CLIENTS = 5
WS_RATE_HZ = 20.0
REST_PER_S = 5.0
SAMPLE_S = 2.0
WARMUP_FRACTION = 0.15
TRAJECTORY_S = 20.0  # wall time per loop
RAW_TOPIC = "/mavlink/raw"
VEHICLE_SYSTEM, VEHICLE_COMPONENT = 1, 1  # the simulator's autopilot
ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
# 256 of the ~620 frames per second of vehicle time the ground station's rates ask for
MAX_ATTITUDE_GAP_S = 0.2
TARGET_RSS_GROWTH_PCT = 10.0
# The simulator paces itself at SPEED and cannot run ahead of that; it gives up lag beyond
# Runner.MAX_CATCH_UP_S of wall time rather than burst to catch up, so a run at pace still
# loses a little. Within this fraction of SPEED counts as flown at the speed factor.
PACE_TOLERANCE = 0.01
# COM_OF_LOSS_T counts vehicle time: at 10x the wall-clock setpoint stream is ten times
# sparser to the vehicle, and its default 1 s would be 100 ms of wall time (one CPU hiccup
# of a busy machine, then failsafe, landing, disarm: the soak's flight over). 1 s of wall time.
OFFBOARD_LOSS_S = SPEED * 1.0
# Hover-and-loops endurance of the VoliroX battery to BAT_LOW_THR, s of vehicle time: ~1,070 s
# measured (2026-12-18 run), rounded down; tests/sim/test_soak_vehicle.py checks the scaled
# battery against the simulator's own drain.
ENDURANCE_TO_LOW_S = 1000.0
RECOVERY_WAIT_S = 60.0  # a failsafe landing to the ground and its auto-disarm, wall time
# The benchmark's own look at a running loop: at wait_for's default 50 ms it would be 20
# requests a second, four times the load generator's REST load, on the measured process.
LOOP_POLL_S = 0.5
MODE_SETTLE_S = 5.0  # a mode change to show in the state (HEARTBEAT at 1 Hz vehicle time)


def battery_scale(sim_s: float) -> int:
    """Battery capacity factor for ``sim_s`` of vehicle time with a quarter to spare."""
    return max(1, math.ceil(1.25 * sim_s / ENDURANCE_TO_LOW_S))


BATTERY_SCALE = battery_scale(SIM_S)


def soak_vehicle_toml(scale: int, base: Path = DEFAULT_CONFIG_PATH) -> str:
    """The VoliroX config with ``scale`` x its battery capacity per pack (nothing else)."""
    text = base.read_text(encoding="utf-8")
    pattern = re.compile(r"^(capacity_mah_per_pack\s*=\s*)([0-9.]+)", re.MULTILINE)
    match = pattern.search(text)
    if match is None:
        raise RuntimeError(f"{base}: no capacity_mah_per_pack to scale")
    return pattern.sub(f"\\g<1>{float(match.group(2)) * scale!r}", text, count=1)


def vehicle_frames(data: bytes) -> list[tuple[int, int, int]]:
    """(sequence, message id, time_boot_ms or -1) of each MAVLink 2 frame of the vehicle's
    autopilot (system 1, component 1) in one raw record; time_boot_ms for ATTITUDE_QUATERNION
    only (its first field; MAVLink 2 truncates a payload's trailing zero bytes)."""
    out = []
    i = 0
    while i + 10 <= len(data) and data[i] == 0xFD:
        n = data[i + 1]
        seq, system, component = data[i + 4], data[i + 5], data[i + 6]
        msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
        if system == VEHICLE_SYSTEM and component == VEHICLE_COMPONENT:
            ms = -1
            if msgid == ATTITUDE_QUATERNION:
                ms = int.from_bytes(data[i + 10 : i + 10 + min(n, 4)].ljust(4, b"\0"), "little")
            out.append((seq, msgid, ms))
        i += 12 + n + (13 if data[i + 2] & 1 else 0)
    return out


def lost_messages(paths: list[Path]) -> dict[str, Any]:
    """Frames of the vehicle missing from the recordings, as a ground station counts MAVLink
    loss: the gaps in the sequence numbers of consecutive frames of one sender, modulo 256
    (pymavlink's ``mav_loss``, QGroundControl's link statistics). The simulator has one
    sequence counter for all its links and only the ground station's carries traffic (the API
    link has no remote), so its frames follow each other without gaps when none is lost. A
    loss of a multiple of 256 frames would not show in the numbers: it shows as a gap of more
    than ``MAX_ATTITUDE_GAP_S`` of vehicle time in the 50 Hz ATTITUDE_QUATERNION stream (256
    frames are 0.4 s of the ~620 per second sent), counted in ``attitude_gaps``."""
    lost = recorded = attitude_gaps = 0
    for path in paths:
        last_seq: int | None = None
        last_ms: int | None = None
        with path.open("rb") as f:
            for _s, _c, message in make_reader(f).iter_messages(topics=[RAW_TOPIC]):
                for seq, mid, ms in vehicle_frames(message.data):
                    recorded += 1
                    if last_seq is not None:
                        lost += (seq - last_seq - 1) % 256
                    last_seq = seq
                    if mid == ATTITUDE_QUATERNION and ms >= 0:
                        if last_ms is not None and ms - last_ms > 1e3 * MAX_ATTITUDE_GAP_S:
                            attitude_gaps += 1
                        last_ms = ms
    return {"lost": lost, "recorded": recorded, "attitude_gaps": attitude_gaps}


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


def vehicle_time_s(c: httpx.Client) -> float:
    return float(state(c)["time_s"])


def ready_to_fly(s: dict[str, Any]) -> bool:
    return bool(s["armed"] and s["landed"] is False and s["mode"] == "HOLD")


def recover(c: httpx.Client, recoveries: Counter[str]) -> None:
    """What an operator does after a failsafe, until the vehicle hovers in HOLD again: wait for
    the link, HOLD if airborne in another mode (a failsafe's LAND), else wait for the landing
    and its auto-disarm (disarm if it does not come) and take off again."""
    wait_for(
        lambda: c.get("/api/health").json()["link"]["state"] == "connected",
        RECOVERY_WAIT_S, "the link back",
    )  # fmt: skip
    try:  # the executor's own HOLD at a loop's end shows with the next HEARTBEAT
        wait_for(lambda: ready_to_fly(state(c)), MODE_SETTLE_S, "HOLD")
        return
    except TimeoutError:
        pass
    s = state(c)
    if s["armed"] and s["landed"] is False:
        if command(c, "hold").status_code == 200:
            recoveries["hold"] += 1
            try:
                wait_for(lambda: ready_to_fly(state(c)), 10.0, "HOLD")
                return
            except TimeoutError:
                pass
        wait_for(lambda: state(c)["landed"] is True, RECOVERY_WAIT_S, "the failsafe landing")
    if state(c)["armed"]:
        try:
            wait_for(lambda: not state(c)["armed"], RECOVERY_WAIT_S, "the auto-disarm")
        except TimeoutError:
            command(c, "disarm", retry_s=10.0)
    take_off(c)
    recoveries["take-off again"] += 1


def fly_loops(
    c: httpx.Client, traj_id: str, vehicle_until_s: float, wall_until_s: float
) -> tuple[Counter[str], Counter[str]]:
    """Execute the trajectory again and again until the vehicle's clock reaches
    ``vehicle_until_s`` or the wall clock (monotonic) ``wall_until_s``; the outcomes of the
    runs and the recoveries from failsafes."""
    outcomes: Counter[str] = Counter()  # "state: message" of each run
    recoveries: Counter[str] = Counter()
    while time.monotonic() < wall_until_s and vehicle_time_s(c) < vehicle_until_s:
        try:
            recover(c, recoveries)
        except (AssertionError, TimeoutError) as exc:  # counted; tried again next round
            recoveries[f"failed: {str(exc)[:80]}"] += 1
            time.sleep(1.0)
            continue
        r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
        if r.status_code != 200:
            detail = str(r.json().get("detail", "")) if r.content else ""
            detail = re.sub(r"[0-9.]+x", "N x", detail)[:70]  # one key per reason, not per rate
            outcomes[f"refused {r.status_code}: {detail}"] += 1
            time.sleep(1.0)
            continue
        wait_for(
            lambda: c.get("/api/executor").json()["state"] != "running",
            TRAJECTORY_S + 60.0,
            "a loop's end",
            poll_s=LOOP_POLL_S,
        )
        status = c.get("/api/executor").json()
        outcomes[f"{status['state']}: {status['message']}"] += 1
    return outcomes, recoveries


def main() -> int:
    workdir = Path(tempfile.mkdtemp(prefix="bench-soak-"))
    gcs = GcsProcess(workdir / "gcs")
    sim = Sim(gcs.link_port, workdir / "sim-logs")
    sim.cmd[sim.cmd.index("--speed") + 1] = f"{SPEED:g}"
    vehicle = workdir / "soak-vehicle.toml"
    vehicle.write_text(soak_vehicle_toml(BATTERY_SCALE), encoding="utf-8")
    # Only the ground station is attached: the API link gets no fixed remote (MAVSDK's 14540),
    # so it streams to nobody instead of a third of the simulator's messages to a closed port.
    sim.cmd[sim.cmd.index("--api-port") + 1] = "0"
    sim.cmd += ["--config", str(vehicle)]
    sim.start()
    assert sim.proc is not None
    sim_pid = sim.proc.pid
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
            vehicle_t0 = vehicle_time_s(c)
            cpu0 = {"sim": cpu_s(sim_pid), "gcs": cpu_s(gcs.pid)}
            load = LoadProcess(LoadSpec(gcs.url, WS_CLIENTS, WS_RATE_HZ, REST_PER_S, WALL_MAX_S))
            sampler.start()  # after the fork: the load generator is a copy of no thread
            outcomes, recoveries = fly_loops(c, traj_id, vehicle_t0 + SIM_S, start + WALL_MAX_S)
            vehicle_s = vehicle_time_s(c) - vehicle_t0
            wall_s = time.monotonic() - start
            # Where the speed goes: each process's CPU per second of vehicle time.
            cpu_ms = {
                f"{name}_cpu_ms_per_vehicle_s": round(1e3 * (now - cpu0[name]) / vehicle_s, 1)
                for name, now in (("sim", cpu_s(sim_pid)), ("gcs", cpu_s(gcs.pid)))
            }
            load.stop()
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
    warm = [kib for t, kib in sampler.samples if t >= WARMUP_FRACTION * wall_s]
    growth = 100.0 * (warm[-1] - warm[0]) / warm[0]
    emit({
        "benchmark": "soak_rss_growth",
        "growth_pct": round(growth, 2),
        "rss_after_warmup_mib": round(warm[0] / 1024, 1),
        "rss_end_mib": round(warm[-1] / 1024, 1),
        "rss_first_mib": round(sampler.samples[0][1] / 1024, 1),
        "rss_peak_mib": round(max(k for _, k in sampler.samples) / 1024, 1),
        "sim_s": SIM_S, "speed": SPEED, "wall_s": round(wall_s, 1),
        "vehicle_s_flown": round(vehicle_s, 1),  # the vehicle's own clock over the run
        "speed_achieved": round(vehicle_s / wall_s, 2), "complete": vehicle_s >= SIM_S,
        **cpu_ms,
        "battery_scale": BATTERY_SCALE,
        "ws_clients": WS_CLIENTS, "ws_min_frames_per_s": round(min(result.frames_per_s()), 2),
        "rest_errors": result.rest_errors, "loops": dict(outcomes),
        "recoveries": dict(recoveries),
        "target_growth_pct_max": TARGET_RSS_GROWTH_PCT,
        "target_speed_min": round(SPEED * (1.0 - PACE_TOLERANCE), 3),
        # the soak: the hour, at the speed factor, with the memory bound
        "pass": growth < TARGET_RSS_GROWTH_PCT and vehicle_s >= SIM_S
        and vehicle_s / wall_s >= SPEED * (1.0 - PACE_TOLERANCE),
    })  # fmt: skip
    paths = sorted((workdir / "gcs" / "flights").glob("*.mcap"))
    raw = lost_messages(paths)
    emit({
        "benchmark": "soak_lost_raw_mavlink",
        **raw,
        "mcap_files": len(paths), "catalog_flights": len(flights),
        "target_lost": 0,
        "pass": raw["lost"] == 0 and raw["attitude_gaps"] == 0 and raw["recorded"] > 0,
    })  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
