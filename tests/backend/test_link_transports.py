"""The link over each transport the issue names besides udpin: udpout, TCP and serial.

A minimal PX4-like vehicle on the other end of a real transport: a UDP socket that answers
whoever sends to it (udpout), a TCP server (tcp), and a pseudo-terminal (serial: the link opens
the pty's slave end as a serial device through pyserial). Byte streams are written in pieces
that split frames, so the link's resynchronising parser is exercised too.
"""

from __future__ import annotations

import asyncio
import os
import socket
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest
from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for_async
from voliro_core.model import VehicleModel
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.dialect import make_mav

MODEL = VehicleModel.default()
PX4, DODECAROTOR = 12, 29
HOLD_CUSTOM_MODE = (4 << 16) | (3 << 24)
SEND_PERIOD_S = 0.05


def _vehicle_frames(mav: Any, k: int) -> bytes:
    """One period of telemetry: HEARTBEAT (PX4, HOLD) and LOCAL_POSITION_NED (NED 1, 2, -1.5)."""
    hb = mav.heartbeat_encode(DODECAROTOR, PX4, 129, HOLD_CUSTOM_MODE, 4).pack(mav)
    pos = mav.local_position_ned_encode(k * 50, 1.0, 2.0, -1.5, 0.0, 0.0, 0.0).pack(mav)
    return bytes(hb + pos)


class _Streamer:
    """Calls ``write(bytes)`` every SEND_PERIOD_S with a period of telemetry, split in three
    pieces that cut through frames; collects what ``read()`` returns."""

    def __init__(self, write: Callable[[bytes], None], read: Callable[[], bytes]) -> None:
        self.write, self.read = write, read
        self.mav = make_mav(None, 1, 1)
        self.received = bytearray()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def start(self) -> _Streamer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def _run(self) -> None:
        k = 0
        while not self._stop.is_set():
            data = _vehicle_frames(self.mav, k)
            cut = (len(data) // 3, 2 * len(data) // 3)
            try:
                for piece in (data[: cut[0]], data[cut[0] : cut[1]], data[cut[1] :]):
                    self.write(piece)
                self.received += self.read()
            except OSError:
                return
            k += 1
            time.sleep(SEND_PERIOD_S)


def _received_types(data: bytes) -> set[str]:
    parser = make_mav(None, 1, 1)
    return {m.get_type() for m in parser.parse_buffer(data) or ()}


async def _connected_link(url: str) -> MavlinkLink:
    link = MavlinkLink(url, MODEL)
    await link.start()
    await link.wait_connected(10.0)
    deadline = time.monotonic() + 5.0
    while link.state.snapshot().position_m is None and time.monotonic() < deadline:
        await asyncio.sleep(0.02)
    return link


async def _check(link: MavlinkLink) -> None:
    s = link.state.snapshot(time.monotonic())
    assert link.link_state == "connected" and link.target_system == 1
    assert s.mode == "HOLD" and s.link.autopilot == "PX4"
    assert s.position_m == pytest.approx([2.0, 1.0, 1.5])  # NED (1, 2, -1.5) -> ENU


async def test_link_tcp_client_to_a_vehicle_server() -> None:
    server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    server.bind(("127.0.0.1", 0))
    server.listen(1)
    port = server.getsockname()[1]
    accepted: list[socket.socket] = []

    def accept() -> None:
        conn, _ = server.accept()
        conn.setblocking(False)
        accepted.append(conn)

    acceptor = threading.Thread(target=accept, daemon=True)
    acceptor.start()
    link = MavlinkLink(f"tcp://127.0.0.1:{port}", MODEL)
    start = asyncio.ensure_future(link.start())
    await asyncio.to_thread(acceptor.join, 10.0)
    assert accepted, "the link did not connect to the TCP server"
    conn = accepted[0]

    def read() -> bytes:
        try:
            return conn.recv(65536)
        except BlockingIOError:
            return b""

    streamer = _Streamer(conn.sendall, read).start()
    try:
        await start
        await link.wait_connected(10.0)
        await asyncio.sleep(0.5)
        await _check(link)
        await asyncio.sleep(1.2)  # the link's own heartbeat (1 Hz) and stream requests come back
    finally:
        await link.stop()
        streamer.stop()
        conn.close()
        server.close()
    assert "HEARTBEAT" in _received_types(bytes(streamer.received))


async def test_link_tcp_server_takes_a_vehicle_that_connects() -> None:
    port = free_tcp_port()
    link = MavlinkLink(f"tcpin://127.0.0.1:{port}", MODEL)
    await link.start()
    vehicle = socket.create_connection(("127.0.0.1", port), 5.0)
    vehicle.setblocking(False)

    def read() -> bytes:
        try:
            return vehicle.recv(65536)
        except BlockingIOError:
            return b""

    streamer = _Streamer(vehicle.sendall, read).start()
    try:
        await link.wait_connected(10.0)
        await wait_for_async(
            lambda: link.state.snapshot().position_m is not None, 5.0, "the vehicle's position"
        )
        await _check(link)
        await asyncio.sleep(1.2)  # the link's own heartbeat (1 Hz) and stream requests come back
    finally:
        await link.stop()
        streamer.stop()
        vehicle.close()
    assert "HEARTBEAT" in _received_types(bytes(streamer.received))


async def test_link_serial_device_over_a_pty() -> None:
    master, slave = os.openpty()
    os.set_blocking(master, False)
    path = os.ttyname(slave)

    def read() -> bytes:
        try:
            return os.read(master, 65536)
        except BlockingIOError:
            return b""

    def write(data: bytes) -> None:
        os.write(master, data)

    streamer = _Streamer(write, read).start()
    link = await _connected_link(f"serial://{path}:921600")
    try:
        await _check(link)
        await asyncio.sleep(1.2)
    finally:
        await link.stop()
        streamer.stop()
        os.close(master)
        os.close(slave)
    assert "HEARTBEAT" in _received_types(bytes(streamer.received))


async def test_link_udpout_sends_first_and_the_vehicle_answers() -> None:
    """udpout: the ground station sends to the vehicle's port (its heartbeat), and the vehicle
    answers to where that came from (as PX4 does with a remote it has heard)."""
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", free_udp_port()))
    vehicle.setblocking(False)
    peer: list[Any] = []
    got = bytearray()

    def write(data: bytes) -> None:
        if peer:
            vehicle.sendto(data, peer[0])

    def read() -> bytes:
        try:
            data, addr = vehicle.recvfrom(65536)
        except BlockingIOError:
            return b""
        if not peer:
            peer.append(addr)
        got.extend(data)
        return data

    # UDP keeps datagrams whole: send each period as one datagram, not in pieces.
    mav = make_mav(None, 1, 1)
    stop = threading.Event()

    def run() -> None:
        k = 0
        while not stop.is_set():
            read()
            write(_vehicle_frames(mav, k))
            k += 1
            time.sleep(SEND_PERIOD_S)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    link = await _connected_link(f"udpout://127.0.0.1:{vehicle.getsockname()[1]}")
    try:
        await _check(link)
    finally:
        await link.stop()
        stop.set()
        thread.join(5.0)
        vehicle.close()
    assert "HEARTBEAT" in _received_types(bytes(got))
