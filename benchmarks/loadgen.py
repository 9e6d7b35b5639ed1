"""Shared pieces of bench_load.py and bench_soak.py (no benchmark here).

- ``GcsProcess``: the ground station as its own process (`voliro-gcs serve`, the real CLI), so
  nothing of the benchmark shares its GIL.
- ``SetpointRelay``: a UDP relay between `voliro-sim run` and the ground station, in a process
  of its own, that notes the kernel receive time (SO_TIMESTAMPNS) of every datagram from the
  ground station carrying SET_POSITION_TARGET_LOCAL_NED: the setpoint stream as the vehicle
  receives it. The relay's own scheduling does not move the stamps.
- ``run_load``: the load generator (N telemetry WebSocket clients at a rate, M REST
  ``/api/state`` requests per second, open loop) in a process of its own; per-client frame
  counts and per-request latencies come back.
- ``rss_kib``, ``cpu_s``: a process's resident set size and CPU time from /proc (psutil is not
  a dependency).
"""

from __future__ import annotations

import array
import asyncio
import contextlib
import json
import multiprocessing
import os
import resource
import selectors
import socket
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import httpx
import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
# AUTH re-exported: the token tests/_support's API helpers (take_off, upload) send
from _support.gcs_server import AUTH as AUTH
from _support.gcs_server import TOKEN
from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for

SET_POSITION_TARGET_LOCAL_NED = 84
_SO_TIMESTAMPNS = 35  # socket(7), Linux; Python's socket module has no name for it
# fork: a child starts at once (spawn re-imports the benchmark, the app with it: 30 s and more
# on a busy machine); the children never touch what the parent's threads hold.
_CTX = multiprocessing.get_context("fork")


def pct(values: Any, q: float) -> float:
    data = np.asarray(values, dtype=float)
    return float(np.percentile(data, q)) if data.size else float("nan")


def summary_ms(values: Any) -> dict[str, float]:
    data = np.asarray(values, dtype=float)
    if not data.size:
        return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan"), "n": 0}
    return {
        "p50_ms": round(pct(data, 50), 2),
        "p99_ms": round(pct(data, 99), 2),
        "max_ms": round(float(data.max()), 2),
        "n": int(data.size),
    }


def rss_kib(pid: int) -> int:
    """VmRSS of ``pid`` in KiB (Linux /proc)."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    raise RuntimeError(f"no VmRSS in /proc/{pid}/status")


def cpu_s(pid: int) -> float:
    """User + system CPU time of ``pid`` so far, s (Linux /proc)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


# ---------------------------------------------------------------------- the ground station
class GcsProcess:
    """`voliro-gcs serve` on free loopback ports; ``url`` once started."""

    def __init__(
        self,
        data_dir: Path | None = None,
        viser: bool = True,
        extra_env: dict[str, str] | None = None,
    ) -> None:
        self.link_port = free_udp_port()
        self.api_port = free_tcp_port()
        self.url = f"http://127.0.0.1:{self.api_port}"
        self.data_dir = data_dir or Path(tempfile.mkdtemp(prefix="bench-gcs-"))
        env = dict(
            os.environ,
            VOLIRO_GCS_TOKEN=TOKEN,
            VOLIRO_GCS_VISER_ENABLED="true" if viser else "false",
            VOLIRO_GCS_VISER_PORT=str(free_tcp_port()),
            **(extra_env or {}),
        )
        self.proc = subprocess.Popen(
            [
                sys.executable, "-m", "voliro_gcs.cli", "serve",
                "--link", f"udpin://127.0.0.1:{self.link_port}",
                "--port", str(self.api_port), "--data-dir", str(self.data_dir),
                "--log-level", "warning",
            ],
            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        )  # fmt: skip

    @property
    def pid(self) -> int:
        return self.proc.pid

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=60.0)

    def wait_up(self, timeout_s: float = 180.0) -> None:
        def up() -> bool:
            if self.proc.poll() is not None:
                err = self.proc.stderr.read().decode() if self.proc.stderr else ""
                raise RuntimeError(f"voliro-gcs serve exited: {err[-2000:]}")
            with httpx.Client(timeout=2.0) as c:
                return c.get(f"{self.url}/api/health").status_code == 200

        wait_for(up, timeout_s, "voliro-gcs serve to answer", retry_on=(httpx.HTTPError,))

    def wait_link(self, timeout_s: float = 180.0) -> None:
        with self.client() as c:
            wait_for(
                lambda: c.get("/api/health").json()["link"]["state"] == "connected",
                timeout_s,
                "the vehicle link",
            )

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)


# ---------------------------------------------------------------------- the relay
def _msgid(datagram: bytes) -> int | None:
    """The first MAVLink message's id in a datagram (v2 0xFD or v1 0xFE)."""
    if len(datagram) >= 10 and datagram[0] == 0xFD:
        return int(datagram[7] | datagram[8] << 8 | datagram[9] << 16)
    if len(datagram) >= 6 and datagram[0] == 0xFE:
        return int(datagram[5])
    return None


def frame_keys(data: bytes) -> list[int]:
    """One key per MAVLink frame in ``data``: sequence, message id, CRC, system, component
    packed in 64 bits, the same for the frame wherever it is seen (relay, MCAP raw channel)."""
    keys = []
    i = 0
    while i < len(data):
        if data[i] == 0xFD and i + 10 <= len(data):
            n = data[i + 1]
            size = 12 + n + (13 if data[i + 2] & 1 else 0)
            seq, sysid, compid = data[i + 4], data[i + 5], data[i + 6]
            msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            crc_at = i + 10 + n
        elif data[i] == 0xFE and i + 6 <= len(data):
            n = data[i + 1]
            size = 8 + n
            seq, sysid, compid, msgid = data[i + 2], data[i + 3], data[i + 4], data[i + 5]
            crc_at = i + 6 + n
        else:
            break
        if crc_at + 2 > len(data):
            break
        crc = data[crc_at] | data[crc_at + 1] << 8
        keys.append(seq | (msgid & 0xFFFFFF) << 8 | crc << 32 | sysid << 48 | compid << 56)
        i += size
    return keys


def _recv_stamped(sock: socket.socket) -> tuple[bytes, Any, float]:
    anc = socket.CMSG_SPACE(struct.calcsize("ll"))
    data, ancdata, _flags, addr = sock.recvmsg(65535, anc)
    stamp = time.time()
    for level, kind, raw in ancdata:
        if level == socket.SOL_SOCKET and kind == _SO_TIMESTAMPNS:
            sec, nsec = struct.unpack("ll", raw[: struct.calcsize("ll")])
            stamp = sec + nsec * 1e-9
    return data, addr, stamp


def _relay_main(listen_port: int, gcs_port: int, conn: Connection) -> None:
    """Relay sim <-> ground station; on "take" send back and forget the setpoint stamps
    (CLOCK_REALTIME, s), on "frames" the keys of the frames relayed to the ground station
    (``frame_keys``); on "stop" end."""
    to_sim = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to_sim.bind(("127.0.0.1", listen_port))
    to_gcs = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    to_gcs.bind(("127.0.0.1", 0))
    to_gcs.setsockopt(socket.SOL_SOCKET, _SO_TIMESTAMPNS, 1)
    for s in (to_sim, to_gcs):
        s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        s.setblocking(False)
    sel = selectors.DefaultSelector()
    sel.register(to_sim, selectors.EVENT_READ, "sim")
    sel.register(to_gcs, selectors.EVENT_READ, "gcs")
    sel.register(conn.fileno(), selectors.EVENT_READ, "ctl")
    sim_addr: Any = None
    stamps = array.array("d")
    relayed = array.array("Q")
    conn.send("ready")
    while True:
        for key, _ in sel.select(1.0):
            if key.data == "ctl":
                cmd = conn.recv()
                if cmd == "stop":
                    return
                if cmd == "frames":
                    conn.send(relayed.tobytes())
                    relayed = array.array("Q")
                    continue
                conn.send(stamps.tobytes())
                stamps = array.array("d")
                continue
            sock: socket.socket = key.fileobj  # type: ignore[assignment]
            with contextlib.suppress(BlockingIOError):
                while True:
                    if key.data == "sim":
                        data, sim_addr = sock.recvfrom(65535)
                        to_gcs.sendto(data, ("127.0.0.1", gcs_port))
                        relayed.extend(frame_keys(data))
                    else:
                        data, _addr, stamp = _recv_stamped(sock)
                        if _msgid(data) == SET_POSITION_TARGET_LOCAL_NED:
                            stamps.append(stamp)
                        if sim_addr is not None:
                            to_sim.sendto(data, sim_addr)


class SetpointRelay:
    """The relay process: the simulator sends to ``port``, the relay to ``gcs_port``."""

    def __init__(self, gcs_port: int) -> None:
        self.port = free_udp_port()
        self._conn, child = _CTX.Pipe()
        self.proc = _CTX.Process(target=_relay_main, args=(self.port, gcs_port, child), daemon=True)
        self.proc.start()
        if not self._conn.poll(60.0):
            raise RuntimeError("the setpoint relay did not start")
        self._conn.recv()

    def take(self) -> np.ndarray:
        """Arrival times (CLOCK_REALTIME, s) of setpoints since the last take."""
        self._conn.send("take")
        return np.frombuffer(self._conn.recv(), dtype=np.float64)

    def frames(self) -> np.ndarray:
        """Keys (``frame_keys``) of the frames relayed to the ground station, in order, since
        the last call."""
        self._conn.send("frames")
        return np.frombuffer(self._conn.recv(), dtype=np.uint64)

    def stop(self) -> None:
        with contextlib.suppress(OSError, BrokenPipeError):
            self._conn.send("stop")
        self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()


def gaps_ms(arrivals: np.ndarray, start: float, end: float) -> np.ndarray:
    """Gaps between consecutive arrivals inside [start, end] (same clock), ms."""
    inside = np.sort(arrivals[(arrivals >= start) & (arrivals <= end)])
    return np.diff(inside) * 1000.0


# ---------------------------------------------------------------------- the load generator
@dataclass
class LoadSpec:
    url: str
    ws_clients: int
    ws_rate_hz: float
    rest_per_s: float
    duration_s: float
    connect_timeout_s: float = 60.0


@dataclass
class LoadResult:
    """Counts and latencies inside the measured window (wall clock, CLOCK_REALTIME s)."""

    window_start: float
    window_end: float
    frames: list[int]  # per WebSocket client
    rest_latency_ms: list[float]
    rest_errors: int
    ws_errors: list[str] = field(default_factory=list)
    cpu_s: float = 0.0  # the load generator's own CPU time (is it the bottleneck?)
    wall_s: float = 0.0

    def frames_per_s(self) -> list[float]:
        span = self.window_end - self.window_start
        return [n / span for n in self.frames]


async def _ws_client(
    url: str, counts: list[int], i: int, measuring: asyncio.Event, stop: asyncio.Event,
    connected: asyncio.Event | None, errors: list[str],
) -> None:  # fmt: skip
    import websockets

    try:
        async with websockets.connect(url, open_timeout=60, max_size=None) as ws:
            if connected is not None:
                connected.set()
            while not stop.is_set():
                try:
                    await asyncio.wait_for(ws.recv(), timeout=0.5)
                except TimeoutError:
                    continue
                if measuring.is_set():
                    counts[i] += 1
    except Exception as exc:  # counted frames stay; the failure is reported
        errors.append(f"client {i}: {type(exc).__name__}: {exc}")
        if connected is not None:
            connected.set()


async def _rest(client: httpx.AsyncClient, latencies: list[float], errors: list[int]) -> None:
    t0 = time.perf_counter()
    try:
        r = await client.get("/api/state")
        r.raise_for_status()
    except httpx.HTTPError:
        errors[0] += 1
    latencies.append((time.perf_counter() - t0) * 1000.0)


async def _load(spec: LoadSpec, stop_early: Connection | None = None) -> LoadResult:
    """The load for ``spec.duration_s``, or until a message arrives on ``stop_early``."""
    ws_url = spec.url.replace("http://", "ws://") + f"/api/ws/telemetry?rate_hz={spec.ws_rate_hz:g}"
    counts = [0] * spec.ws_clients
    measuring, stop = asyncio.Event(), asyncio.Event()
    ws_errors: list[str] = []
    connected = [asyncio.Event() for _ in range(spec.ws_clients)]
    clients = [
        asyncio.create_task(_ws_client(ws_url, counts, i, measuring, stop, connected[i], ws_errors))
        for i in range(spec.ws_clients)
    ]
    await asyncio.wait_for(
        asyncio.gather(*(c.wait() for c in connected)), timeout=spec.connect_timeout_s
    )
    latencies: list[float] = []
    rest_errors = [0]
    limits = httpx.Limits(max_connections=200, max_keepalive_connections=200)
    async with httpx.AsyncClient(base_url=spec.url, timeout=60.0, limits=limits) as client:
        await asyncio.sleep(1.0)  # every client's first frames in
        measuring.set()
        start_wall, start = time.time(), time.monotonic()
        requests: list[asyncio.Task[None]] = []
        n = 0
        # open loop: requests leave on schedule whether or not earlier ones came back
        while (now := time.monotonic()) < start + spec.duration_s:
            if stop_early is not None and stop_early.poll():
                break
            if spec.rest_per_s > 0 and now >= start + n / spec.rest_per_s:
                requests.append(asyncio.create_task(_rest(client, latencies, rest_errors)))
                n += 1
                continue
            await asyncio.sleep(0.002)
        measuring.clear()
        end_wall = start_wall + (time.monotonic() - start)
        stop.set()
        await asyncio.gather(*requests)
    await asyncio.gather(*clients)
    return LoadResult(start_wall, end_wall, counts, latencies, rest_errors[0], ws_errors)


def _load_main(spec: LoadSpec, conn: Connection) -> None:
    try:
        t0 = time.monotonic()
        result = asyncio.run(_load(spec, conn))
        usage = resource.getrusage(resource.RUSAGE_SELF)
        result.cpu_s = usage.ru_utime + usage.ru_stime
        result.wall_s = time.monotonic() - t0
        conn.send(("ok", result))
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))


class LoadProcess:
    """The load generator in its own process; ``result()`` waits for it (``stop()`` ends it
    early)."""

    def __init__(self, spec: LoadSpec) -> None:
        self.spec = spec
        self._conn, child = _CTX.Pipe()
        self.proc = _CTX.Process(target=_load_main, args=(spec, child), daemon=True)
        self.proc.start()

    def stop(self) -> None:
        """End the load now, before ``spec.duration_s`` (then ``result()``); a load that
        already ended (its result waiting, its end of the pipe closed) is left as it is."""
        with contextlib.suppress(OSError):
            self._conn.send("stop")

    def result(self) -> LoadResult:
        timeout_s = self.spec.duration_s + self.spec.connect_timeout_s + 120.0
        if not self._conn.poll(timeout_s):
            self.proc.kill()
            raise RuntimeError("the load generator did not finish")
        status, value = self._conn.recv()
        self.proc.join(10.0)
        if status != "ok":
            raise RuntimeError(f"the load generator failed: {value}")
        result: LoadResult = value
        return result


def emit(record: dict[str, Any]) -> None:
    print(json.dumps(record), flush=True)
