"""Link flood benchmark: the 250 Hz setpoint stream while 3,000 spoofing senders talk to us.

A vehicle on loopback UDP (heartbeat 5 Hz, records the arrival of every SET_ATTITUDE_TARGET)
and a ``MavlinkLink`` pinned to it; a thread sends 6-DOF setpoints at 250 Hz. First a
baseline phase without anyone else, then a flood phase: a separate process with 3,000 UDP
sockets, each sending the vehicle's HEARTBEAT (system 1 component 1, armed OFFBOARD) once a
second (3,000 datagrams/s in all), counting what comes back to them. Printed per phase: the
setpoint rate and inter-arrival gaps at the vehicle, the link state, our RSS; for the flood
also the datagrams the spoofers received (target 0) and the component table's size.

Issue 11's figure with pymavlink's udpin: 3,000 senders cut the stream to 5 Hz and made the
link "lost". Targets: flood rate >= 95 % of the baseline's, no loss of link, 0 replies.

Prints one JSON object per line.
"""

from __future__ import annotations

import asyncio
import json
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.dialect import DIALECT, make_mav

mavlink: Any = DIALECT
SETPOINT_HZ = 250.0
PHASE_S = 6.0
SENDERS = 3000
SETPOINT_ID = mavlink.MAVLINK_MSG_ID_SET_ATTITUDE_TARGET
HOVER = Setpoint.hold(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]))

FLOODER = textwrap.dedent(
    """
    import socket, sys, time
    from voliro_core.mavlink.dialect import voliro as mavlink
    port, n, duration = int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3])

    def drain(s):
        # datagrams from the ground station's port only (not other traffic to a reused port)
        n = 0
        try:
            while True:
                _data, src = s.recvfrom(65535)
                n += src == ("127.0.0.1", port)
        except BlockingIOError:
            return n

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    socks = []
    for _ in range(n):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.bind(("127.0.0.1", 0))
        s.setblocking(False)
        socks.append(s)
    print("ready", flush=True)
    sys.stdin.readline()
    hb = mav.heartbeat_encode(29, 12, 1 | 128, 6 << 16, 4).pack(mav)
    t0 = time.monotonic()
    sent = replies = k = 0
    while time.monotonic() - t0 < duration:
        socks[k % n].sendto(hb, ("127.0.0.1", port))
        sent += 1
        k += 1
        if k % n == 0:
            for s in socks:
                replies += drain(s)
        time.sleep(max(0.0, t0 + k / n - time.monotonic()))  # each socket once a second
    time.sleep(1.0)
    replies += sum(drain(s) for s in socks)
    print(sent, replies, flush=True)
    """
)


class BenchVehicle:
    """Heartbeat at 5 Hz to the link; arrival times of our setpoints (time.perf_counter)."""

    def __init__(self, gcs_port: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.01)
        self.gcs = ("127.0.0.1", gcs_port)
        self.mav = make_mav(None, 1, 1)
        self.arrivals: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> BenchVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _run(self) -> None:
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if now >= next_hb:
                hb = self.mav.heartbeat_encode(29, 12, 1, 4 << 16 | 3 << 24, 4).pack(self.mav)
                self.sock.sendto(hb, self.gcs)
                next_hb = now + 0.2
            try:
                data = self.sock.recv(65535)
            except TimeoutError:
                continue
            at = time.perf_counter()
            i = 0
            while i + 12 <= len(data) and data[i] == 0xFD:  # whole MAVLink 2 frames
                if data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16 == SETPOINT_ID:
                    self.arrivals.append(at)
                i += 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def stream(link: MavlinkLink, duration_s: float) -> None:
    period = 1.0 / SETPOINT_HZ
    t0 = time.perf_counter()
    k = 0
    while time.perf_counter() - t0 < duration_s:
        link.send_setpoint_6dof(HOVER)
        k += 1
        time.sleep(max(0.0, t0 + k * period - time.perf_counter()))


def phase_stats(arrivals: list[float], start: float, end: float) -> dict[str, Any]:
    times = [t for t in arrivals if start <= t < end]
    gaps_ms = np.diff(times) * 1e3 if len(times) > 1 else np.array([float("nan")])
    return {
        "rate_hz": round(len(times) / (end - start), 1),
        "gap_p50_ms": round(float(np.percentile(gaps_ms, 50)), 2),
        "gap_p99_ms": round(float(np.percentile(gaps_ms, 99)), 2),
        "gap_max_ms": round(float(np.max(gaps_ms)), 2),
    }


async def run() -> list[dict[str, Any]]:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    vehicle = BenchVehicle(port).start()
    link = MavlinkLink(f"udpin://127.0.0.1:{port}", VehicleModel.default(), stream_rates_hz={})
    states: list[str] = []
    link.add_link_listener(lambda _old, new: states.append(new))
    await link.start()
    flooder = await asyncio.create_subprocess_exec(
        sys.executable, "-c", FLOODER, str(port), str(SENDERS), str(PHASE_S),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE,
    )  # fmt: skip
    assert flooder.stdout is not None and flooder.stdin is not None
    try:
        await link.wait_connected(10.0)
        await flooder.stdout.readline()  # sockets open
        rss_before = rss_mb()
        t0 = time.perf_counter()
        await asyncio.to_thread(stream, link, PHASE_S)
        t1 = time.perf_counter()
        flooder.stdin.write(b"go\n")
        await flooder.stdin.drain()
        await asyncio.to_thread(stream, link, PHASE_S)
        t2 = time.perf_counter()
        sent, replies = (int(x) for x in (await flooder.stdout.readline()).split())
        await flooder.wait()
        lost = "lost" in states
        base = phase_stats(vehicle.arrivals, t0, t1)
        flood = phase_stats(vehicle.arrivals, t1, t2)
        return [
            {"benchmark": "link_flood_baseline", "setpoint_hz": SETPOINT_HZ, **base,
             "rss_mb": round(rss_before, 1)},
            {"benchmark": "link_flood", "senders": SENDERS, "spoofed_datagrams": sent,
             "replies_to_spoofers": replies, **flood, "baseline_rate_hz": base["rate_hz"],
             "baseline_gap_p99_ms": base["gap_p99_ms"], "link_lost": lost,
             "components_listed": len(link.component_list()),
             "components_forgotten": link.components.forgotten,
             "rss_mb": round(rss_mb(), 1), "rss_before_mb": round(rss_before, 1),
             "pass": replies == 0 and not lost and flood["rate_hz"] >= 0.95 * base["rate_hz"]},
        ]  # fmt: skip
    finally:
        if flooder.returncode is None:
            flooder.kill()
        await link.stop()
        vehicle.stop()


def main() -> int:
    results = asyncio.run(run())
    for r in results:
        print(json.dumps(r))
    return 0 if all(r.get("pass", True) for r in results) else 1


if __name__ == "__main__":
    sys.exit(main())
