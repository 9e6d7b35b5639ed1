"""Telemetry fan-out (api/telemetry.py): one frame built per tick, the same bytes to every client.

Real WebSocket clients against the real app under uvicorn, fed by the PX4-like UDP peer; the
mailbox and schedule logic on their own with explicit times. No timing thresholds: counts of
frames within generous waits.
"""

from __future__ import annotations

import asyncio
import base64
import os
import socket
import threading
from collections.abc import Callable, Iterator
from typing import Any

import httpx
import pytest
import websockets.sync.client as ws_client
from _support.gcs_server import GcsServer, make_settings
from _support.ports import free_udp_port
from _support.waiting import wait_for
from voliro_gcs.api.telemetry import ClientSlot, Frame, FrameSchedule, TelemetryHub
from voliro_gcs.state.models import VehicleState

CLIENTS = 6
RATE_HZ = 20.0
FRAMES = 40  # per client, after every client is connected
WAIT_S = 60.0  # generous: the frames take 2 s on an idle machine


@pytest.fixture(scope="module")
def gcs_port() -> int:
    """Overrides conftest's per-test port: the module's ground station listens here."""
    return free_udp_port()


@pytest.fixture(scope="module")
def gcs(gcs_port: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path_factory.mktemp("gcs-data"), gcs_port)).start()
    yield server
    server.stop()


@pytest.fixture
def vehicle(vehicle_factory: Callable[..., Any], gcs: GcsServer) -> Any:
    peer = vehicle_factory()
    gcs.wait_link("connected")
    return peer


class Reader:
    """A telemetry client in a thread, keeping every frame's text."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.frames: list[str] = []
        self.connected = threading.Event()
        self.error: BaseException | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> Reader:
        self._thread.start()
        return self

    def _run(self) -> None:
        try:
            with ws_client.connect(self.url, open_timeout=30) as ws:
                self.connected.set()
                while not self._stop.is_set():
                    try:
                        self.frames.append(str(ws.recv(timeout=1.0)))
                    except TimeoutError:
                        continue
        except BaseException as exc:  # reported by the test, not lost in the thread
            self.error = exc
            self.connected.set()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(10.0)


def ws_url(gcs: GcsServer, rate_hz: float) -> str:
    return gcs.url.replace("http://", "ws://") + f"/api/ws/telemetry?rate_hz={rate_hz:g}"


@pytest.fixture
def readers(gcs: GcsServer) -> Iterator[list[Reader]]:
    started: list[Reader] = []
    yield started
    for r in started:
        r.stop()


def connect_readers(gcs: GcsServer, n: int, into: list[Reader]) -> list[Reader]:
    new = [Reader(ws_url(gcs, RATE_HZ)).start() for _ in range(n)]
    into.extend(new)
    for r in new:
        assert r.connected.wait(30.0), "a telemetry client did not connect"
        assert r.error is None, r.error
    return new


def wait_frames(readers: list[Reader], marks: list[int], frames: int, what: str) -> None:
    def enough() -> bool:
        for r in readers:
            assert r.error is None, r.error
        return all(len(r.frames) - m >= frames for r, m in zip(readers, marks, strict=True))

    wait_for(enough, WAIT_S, what, detail=lambda: str([len(r.frames) for r in readers]))


# ---------------------------------------------------------------------- through uvicorn
def test_fanout_clients_of_one_rate_receive_the_same_frames(
    gcs: GcsServer, vehicle: Any, readers: list[Reader]
) -> None:
    """Each frame's JSON is built once and sent to all: clients share identical frames (a
    per-client build would differ in every frame, the heartbeat age at the least)."""
    clients = connect_readers(gcs, CLIENTS, readers)
    marks = [len(r.frames) for r in clients]  # from here on every client is subscribed
    wait_frames(clients, marks, FRAMES, f"{FRAMES} frames to each of {CLIENTS} clients")
    seen = [set(r.frames[m:]) for r, m in zip(clients, marks, strict=True)]
    for i, frames in enumerate(seen[1:], start=1):
        assert frames & seen[0], f"client {i} shares no frame with client 0"
    distinct = set().union(*seen)
    assert len(distinct) < sum(len(s) for s in seen)


def test_fanout_client_that_never_reads_does_not_stall_the_others(
    gcs: GcsServer, vehicle: Any, readers: list[Reader]
) -> None:
    hub: TelemetryHub = gcs.services.telemetry
    before = connect_readers(gcs, 2, readers)
    stalled = stalled_client(gcs, rate_hz=100.0)
    try:
        # the server really is holding frames back for it: its mailbox overwrote some
        wait_for(
            lambda: any(s.rate_hz == 100.0 and s.dropped > 0 for s in hub.client_slots()),
            WAIT_S,
            "the stalled client's frames to be dropped, not queued",
        )
        after = connect_readers(gcs, 2, readers)
        everyone = before + after
        marks = [len(r.frames) for r in everyone]
        wait_frames(everyone, marks, FRAMES, f"{FRAMES} frames to each client beside the stall")
        with httpx.Client(base_url=gcs.url, timeout=30.0) as c:
            assert c.get("/api/state").status_code == 200
    finally:
        stalled.close()


def stalled_client(gcs: GcsServer, rate_hz: float) -> socket.socket:
    """A WebSocket client that completes the handshake and then never reads (tiny receive
    buffer, so the server's sends back up at once)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 2048)
    sock.connect(("127.0.0.1", gcs.port))
    key = base64.b64encode(os.urandom(16)).decode()
    sock.sendall(
        (
            f"GET /api/ws/telemetry?rate_hz={rate_hz:g} HTTP/1.1\r\n"
            f"Host: 127.0.0.1:{gcs.port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
            f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n"
        ).encode()
    )
    sock.settimeout(30.0)
    head = b""
    while b"\r\n\r\n" not in head:
        chunk = sock.recv(1)
        assert chunk, "the server closed the connection during the handshake"
        head += chunk
    assert head.startswith(b"HTTP/1.1 101"), head
    return sock


def test_fanout_state_endpoint_matches_the_telemetry_json(gcs: GcsServer, vehicle: Any) -> None:
    with httpx.Client(base_url=gcs.url, timeout=30.0) as c:
        wait_for(lambda: c.get("/api/state").json()["position_m"] is not None, 10.0, "a pose")
        rest = c.get("/api/state")
    assert rest.headers["content-type"] == "application/json"
    with ws_client.connect(ws_url(gcs, RATE_HZ), open_timeout=30) as ws:
        frame = VehicleState.model_validate_json(ws.recv(timeout=30))
    assert VehicleState.model_validate_json(rest.content).model_fields_set == (
        frame.model_fields_set
    )


# ---------------------------------------------------------------------- the pieces alone
def make_frame(seq: int) -> Frame:
    state = VehicleState()
    return Frame(seq, float(seq), state, state.model_dump_json())


def test_client_slot_keeps_only_the_latest_frame_and_counts_the_dropped() -> None:
    async def run() -> tuple[Frame, int]:
        slot = ClientSlot(20.0)
        for seq in (1, 2, 3):
            slot.offer(make_frame(seq))
        return await slot.next(), slot.dropped

    frame, dropped = asyncio.run(run())
    assert frame.seq == 3
    assert dropped == 2


def test_client_slot_closed_wakes_its_sender_with_none() -> None:
    async def run() -> Frame | None:
        slot = ClientSlot(20.0)
        waiter = asyncio.ensure_future(slot.next())
        await asyncio.sleep(0)
        slot.close()
        return await waiter

    assert asyncio.run(run()) is None


def test_frame_schedule_sends_fresh_data_within_the_window_else_at_its_end() -> None:
    sched = FrameSchedule(rate_hz=10.0, now_s=0.0)  # windows of 0.1 s, the first 0..0.1
    assert not sched.due(0.05)  # nothing new: waits for the window's end
    assert sched.due(0.1)
    sched.taken(0.1)  # next window 0.1..0.2
    sched.unsent_fresh = True
    assert sched.due(0.11)  # fresh data inside the window goes at once
    sched.taken(0.12)
    assert not sched.due(0.15)


def test_frame_schedule_restarts_its_grid_after_a_stall() -> None:
    sched = FrameSchedule(rate_hz=10.0, now_s=0.0)
    sched.taken(5.0)  # the loop stalled for 5 s: no burst of 50 overdue frames
    assert not sched.due(5.01)
    assert sched.due(5.1)


def test_hub_latest_builds_anew_after_invalidate() -> None:
    builds: list[int] = []

    def build() -> VehicleState:
        builds.append(1)
        return VehicleState()

    async def run() -> tuple[Frame, Frame]:
        hub = TelemetryHub(build, asyncio.Event())
        first = hub.latest()
        hub.invalidate()
        return first, hub.latest()

    first, second = asyncio.run(run())
    assert second.seq == first.seq + 1
    assert len(builds) == 2


def test_hub_run_ends_when_cancelled_at_any_step_of_a_wake_up() -> None:
    """Cancelling run() ends it whichever await it is suspended at: a cancellation that arrived
    while it tidied up its waiters after a wake-up was once swallowed, run() went on for ever,
    and the ground station's shutdown hung (CI: `serve` still running 120 s after SIGTERM)."""

    async def run() -> list[int]:
        ignored: list[int] = []
        for steps in range(12):  # every loop step of a wake-up and the next wait
            fresh = asyncio.Event()
            task = asyncio.ensure_future(TelemetryHub(VehicleState, fresh).run())
            await asyncio.sleep(0)  # run() waits for data
            fresh.set()
            for _ in range(steps):
                await asyncio.sleep(0)
            task.cancel()
            # ends within a few loop steps; 30 s only tells "ended" from "runs for ever"
            done, _ = await asyncio.wait({task}, timeout=30.0)
            if task not in done:
                ignored.append(steps)
                task.cancel()
                await asyncio.wait({task}, timeout=1.0)
        return ignored

    assert asyncio.run(run()) == []


class _Msg:
    def __init__(self, kind: str) -> None:
        self.kind = kind

    def get_type(self) -> str:
        return self.kind


class _RecordingLoop:
    def __init__(self) -> None:
        self.calls: list[Any] = []

    def call_soon_threadsafe(self, callback: Any) -> None:
        self.calls.append(callback)
        callback()  # as the loop would, at once


def test_notifier_wakes_per_pose_at_1x_and_at_most_every_10_ms_at_10x() -> None:
    from voliro_gcs.api.services import StateNotifier

    notifier = StateNotifier()
    loop = _RecordingLoop()
    notifier.bind(loop)  # type: ignore[arg-type]
    fresh = notifier.subscribe()
    pose = _Msg("LOCAL_POSITION_NED")
    for k in range(50):  # 1 s of a 50 Hz pose at 1x: every one wakes the hub
        notifier.on_message(pose, k * 20_000_000)
    assert len(loop.calls) == 50 and fresh.is_set()
    t0 = 2_000_000_000
    for k in range(500):  # 1 s at 10x: a pose every 2 ms, a wake-up every 10 ms
        notifier.on_message(pose, t0 + k * 2_000_000)
        notifier.on_message(_Msg("ESC_STATUS"), t0 + k * 2_000_000 + 1)  # never a trigger
    assert len(loop.calls) == 50 + 100
    assert notifier.wakes == len(loop.calls)
