"""Latency benchmark: vehicle timestamp -> WebSocket client, and -> viser scene update.

A PX4-like sender in this process (tests/_support's PacedPoseVehicle) streams
LOCAL_POSITION_NED + ATTITUDE_QUATERNION at 50 Hz over loopback UDP, each stamped
(time_boot_ms) exactly on a millisecond of this process's monotonic clock, so "vehicle time"
maps to wall time without offset.

1. ``vehicle_to_ws``: the ground station runs as its own process (`voliro-gcs serve`, the real
   CLI); a WebSocket client here asks for /api/ws/telemetry and takes, for every new
   boot_time_ms, (receipt - vehicle time). CLOCK_MONOTONIC is shared by all processes on the
   machine. Reported at rate_hz 50 and 100. Target: p99 < 20 ms.
2. ``vehicle_to_scene``: a MavlinkLink feeding the VehicleScene (viser, its own 30 Hz update
   thread woken by each pose, at most 60 Hz and at least 30 Hz, as the app wires it) in this
   process; the scene's update hook takes (update applied and queued to the browsers -
   vehicle time) per new vehicle time. Also the rate the 3D view reaches a browser: a client of
   viser's websocket protocol (as the web client connects) counts the update messages per
   second while the vehicle streams (target >= 30 per s, the issue's figure).
Baseline (same run): raw UDP round trip on loopback between two sockets, one-way = RTT / 2.

Prints one JSON object per line.
"""

from __future__ import annotations

import asyncio
import json
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import viser
import websockets.sync.client as ws_client
from voliro_core.model import VehicleModel
from voliro_gcs.link import MavlinkLink
from voliro_gcs.scene import SceneInput, VehicleScene, scene_input_from_state
from websockets.typing import Subprotocol

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from _support.ports import free_tcp_port, free_udp_port
from _support.px4_peers import PacedPoseVehicle

VEHICLE_RATE_HZ = 50.0
MEASURE_S = 8.0
SETTLE_S = 10.0
TARGET_P99_MS = 20.0
TARGET_SCENE_UPDATES_PER_S = 30.0
POSE = "LOCAL_POSITION_NED"  # the app redraws the scene on this message (voliro_gcs.app)


def pct(values: list[float], q: float) -> float:
    data = sorted(values)
    if not data:
        return float("nan")
    k = min(len(data) - 1, max(0, round(q / 100.0 * (len(data) - 1))))
    return data[k]


def udp_rtt_ms(samples: int = 2000) -> list[float]:
    """Raw loopback UDP round trips (the baseline)."""
    a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    a.bind(("127.0.0.1", 0))
    b.bind(("127.0.0.1", 0))
    b.settimeout(1.0)
    a.settimeout(1.0)
    stop = threading.Event()

    def echo() -> None:
        while not stop.is_set():
            try:
                data, addr = b.recvfrom(2048)
            except TimeoutError:
                continue
            b.sendto(data, addr)

    t = threading.Thread(target=echo, daemon=True)
    t.start()
    out = []
    payload = b"x" * 100
    for _ in range(samples):
        t0 = time.monotonic_ns()
        a.sendto(payload, b.getsockname())
        a.recvfrom(2048)
        out.append((time.monotonic_ns() - t0) / 1e6)
        time.sleep(0.001)
    stop.set()
    t.join(2.0)
    a.close()
    b.close()
    return out


def measure_ws(rate_hz: float) -> dict[str, Any]:
    link_port = free_udp_port()
    api_port = free_tcp_port()
    data_dir = Path(tempfile.mkdtemp(prefix="bench-latency-"))
    env = dict(os.environ, VOLIRO_GCS_VISER_ENABLED="false", VOLIRO_GCS_TOKEN="bench")
    gcs = subprocess.Popen(
        [
            sys.executable, "-m", "voliro_gcs.cli", "serve",
            "--link", f"udpin://127.0.0.1:{link_port}",
            "--port", str(api_port), "--data-dir", str(data_dir),
            "--log-level", "warning",
        ],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    vehicle = PacedPoseVehicle(link_port, VEHICLE_RATE_HZ).start()
    latencies: list[float] = []
    try:
        url = f"ws://127.0.0.1:{api_port}/api/ws/telemetry?rate_hz={rate_hz:g}"
        deadline = time.monotonic() + 60.0
        while True:
            try:
                ws = ws_client.connect(url, open_timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        with ws:
            # wait for the link and the service's start-up work (validator warm-up compiles
            # kernels for a few seconds), then measure
            while json.loads(ws.recv(timeout=10))["link"]["state"] != "connected":
                pass
            settle_end = time.monotonic() + SETTLE_S
            while time.monotonic() < settle_end:
                ws.recv(timeout=10)
            seen: set[int] = set()
            end = time.monotonic() + MEASURE_S
            while time.monotonic() < end:
                raw = ws.recv(timeout=5)
                now_s = time.monotonic()
                boot_ms = int(json.loads(raw)["boot_time_ms"])
                if boot_ms in seen or boot_ms == 0:
                    continue
                seen.add(boot_ms)
                latencies.append((now_s - vehicle.vehicle_time_to_monotonic_s(boot_ms)) * 1e3)
    finally:
        vehicle.stop()
        gcs.terminate()
        gcs.wait(10)
    return {
        "p50_ms": statistics.median(latencies),
        "p99_ms": pct(latencies, 99),
        "max_ms": max(latencies),
        "samples": len(latencies),
        "vehicle_updates_s": VEHICLE_RATE_HZ,
    }


async def measure_scene() -> dict[str, Any]:
    model = VehicleModel.default()
    link_port = free_udp_port()
    link = MavlinkLink(f"udpin://127.0.0.1:{link_port}", model)
    scene = VehicleScene(model, "127.0.0.1", free_tcp_port())
    latencies: list[float] = []
    seen: set[float] = set()
    vehicle: PacedPoseVehicle | None = None

    def on_update(inp: SceneInput, applied_ns: int) -> None:
        if vehicle is None or inp.time_s in seen or inp.time_s <= 0:
            return
        seen.add(inp.time_s)
        vt = vehicle.vehicle_time_to_monotonic_s(inp.time_s * 1000.0)
        latencies.append((applied_ns / 1e9 - vt) * 1e3)

    await link.start()
    link.add_listener(lambda msg, _t: scene.notify() if msg.get_type() == POSE else None)
    scene.on_update = on_update
    scene.start(lambda: scene_input_from_state(link.state.snapshot(time.monotonic())))
    vehicle = PacedPoseVehicle(link_port, VEHICLE_RATE_HZ).start()
    browser_stamps: list[float] = []
    measuring = threading.Event()
    done = threading.Event()

    def browser() -> None:
        protocol = Subprotocol(f"viser-v{viser.__version__}")  # what the web client sends
        url = scene.url().replace("http://", "ws://")
        with ws_client.connect(url, open_timeout=10, subprotocols=[protocol]) as ws:
            while not done.is_set():
                try:
                    ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if measuring.is_set():
                    browser_stamps.append(time.monotonic())

    reader = threading.Thread(target=browser, daemon=True)
    try:
        await link.wait_connected(30.0)
        reader.start()
        await asyncio.sleep(1.0)  # the browser's initial scene
        latencies.clear()
        seen.clear()
        updates0 = scene.update_count
        measuring.set()
        t0 = time.monotonic()
        await asyncio.sleep(MEASURE_S)
        measuring.clear()
        measured_s = time.monotonic() - t0
        updates = scene.update_count - updates0
    finally:
        done.set()
        vehicle.stop()
        scene.stop()
        await link.stop()
        reader.join(5.0)
    return {
        "p50_ms": statistics.median(latencies),
        "p99_ms": pct(latencies, 99),
        "max_ms": max(latencies),
        "samples": len(latencies),
        "scene_update_hz": scene.update_hz,
        "scene_updates_per_s": updates / measured_s,
        "browser_updates_per_s": len(browser_stamps) / measured_s,
        "target_browser_updates_per_s": TARGET_SCENE_UPDATES_PER_S,
        "meets_update_target": len(browser_stamps) / measured_s >= TARGET_SCENE_UPDATES_PER_S,
    }


def main() -> int:
    rtt = udp_rtt_ms()
    baseline = {
        "udp_loopback_rtt_p50_ms": statistics.median(rtt),
        "udp_loopback_rtt_p99_ms": pct(rtt, 99),
        "udp_one_way_p50_ms": statistics.median(rtt) / 2,
    }
    for rate in (50.0, 100.0):
        r = measure_ws(rate)
        print(
            json.dumps(
                {
                    "benchmark": "latency",
                    "metric": "vehicle_to_ws_ms",
                    "ws_rate_hz": rate,
                    **r,
                    "target_p99_ms": TARGET_P99_MS,
                    "meets_target": r["p99_ms"] < TARGET_P99_MS,
                    "baseline": baseline,
                }
            ),
            flush=True,
        )
    s = asyncio.run(measure_scene())
    print(
        json.dumps(
            {"benchmark": "latency", "metric": "vehicle_to_scene_ms", **s, "baseline": baseline}
        ),
        flush=True,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
