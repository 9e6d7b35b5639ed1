"""The offboard setpoint stream in its own process (link.setpoint_process), over real UDP.

A PX4-like peer (``FakeVehicle``) receives what the child sends: the setpoint's contents as
the link's own encoding, one source address (the link's socket), MAVLink sequence numbers of
the streamer's component without duplicates or reordering, signatures it verifies; the
executor's stream through the app stops on abort and on link loss; the child is gone after
shutdown and after ``kill -9`` of its parent. Rates and gaps are bench_load.py's business.
"""

from __future__ import annotations

import asyncio
import itertools
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from voliro_core.mavlink import frames
from voliro_core.mavlink.signing import SigningCounters
from voliro_core.trajectory import parse_trajectory
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.setpoint_process import STREAMER_COMPONENT_ID, SetpointStreamProcess

KEY = bytes(range(32))
# FakeVehicle hovers at NED (1, 2, -1.5) facing north: ENU (2, 1, 1.5), yaw 90 deg; a 2 s,
# 0.3 m climb from there (no approach phase)
Q = "0.70710678,0,0,0.70710678"
CLIMB_CSV = f"t,x,y,z,qw,qx,qy,qz\n0,2,1,1.5,{Q}\n2.0,2,1,1.8,{Q}\n"
SETPOINT = "SET_POSITION_TARGET_LOCAL_NED"


class NotingSocket:
    """The peer's socket, noting each datagram's source address (FakeVehicle reads with
    ``recv``)."""

    def __init__(self, sock: Any) -> None:
        self._sock = sock
        self.sources: set[tuple[str, int]] = set()

    def recv(self, size: int) -> bytes:
        data, addr = self._sock.recvfrom(size)
        self.sources.add((str(addr[0]), int(addr[1])))
        return bytes(data)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sock, name)


def noting_vehicle(gcs_port: int, **kwargs: Any) -> tuple[FakeVehicle, NotingSocket]:
    vehicle = FakeVehicle(gcs_port, **kwargs)
    noting = NotingSocket(vehicle.sock)
    vehicle.sock = noting  # type: ignore[assignment]
    return vehicle.start(), noting


def setpoints(vehicle: FakeVehicle) -> list[Any]:
    return [m for m in list(vehicle.received) if m.get_type() == SETPOINT]


def wait_stream_stopped(vehicle: FakeVehicle) -> int:
    """Until no setpoint arrives for a second; the count then."""
    last = [-1, time.monotonic()]

    def quiet() -> bool:
        n = len(setpoints(vehicle))
        if n != last[0]:
            last[:] = [n, time.monotonic()]
        return time.monotonic() - last[1] > 1.0

    wait_for(quiet, 30.0, "the setpoint stream to stop")
    return int(last[0])


@pytest.fixture
def streaming(gcs_port: int) -> Iterator[Any]:
    """``start(signing_key=None) -> (link, stream, vehicle, noting)``, all stopped afterwards."""
    made: list[Any] = []
    loop = asyncio.new_event_loop()

    def start(signing_key: bytes | None = None) -> tuple[Any, ...]:
        vehicle, noting = noting_vehicle(gcs_port, signing_key=signing_key)
        link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", signing_key=signing_key)
        loop.run_until_complete(link.start())
        loop.run_until_complete(link.wait_connected(10.0))
        stream = SetpointStreamProcess(link, 250.0)
        made.append((link, stream, vehicle))
        return link, stream, vehicle, noting

    yield start
    for link, stream, vehicle in made:
        stream.close()
        loop.run_until_complete(link.stop())
        vehicle.stop()
    loop.close()


def test_stream_process_hold_sends_the_link_encoding_from_the_link_address(
    streaming: Any,
) -> None:
    link, stream, vehicle, noting = streaming()
    traj = parse_trajectory(CLIMB_CSV, "csv", name="climb")
    sp = traj.sample(1.0)  # mid-climb: velocity and acceleration feed-forward non-zero
    stream.hold(sp)
    wait_for(lambda: len(setpoints(vehicle)) >= 20, 120.0, "setpoints at the vehicle")
    stream.stop()
    msgs = [m for m in list(vehicle.received) if m.get_srcComponent() == STREAMER_COMPONENT_ID]
    pos = [m for m in msgs if m.get_type() == SETPOINT]
    att = [m for m in msgs if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert len(att) >= len(pos) - 1 > 0
    first = pos[0]
    ned = frames.enu_to_ned
    np.testing.assert_allclose([first.x, first.y, first.z], ned(sp.position_m), atol=1e-6)
    np.testing.assert_allclose([first.vx, first.vy, first.vz], ned(sp.velocity_m_s), atol=1e-6)
    np.testing.assert_allclose(
        [first.afx, first.afy, first.afz], ned(sp.acceleration_m_s2), atol=1e-6
    )
    np.testing.assert_allclose(att[0].q, frames.quat_enu_flu_to_ned_frd(sp.quat_wxyz), atol=1e-6)
    assert all(m.target_system == 1 and m.target_component == 1 for m in pos)
    assert all(m.get_srcSystem() == link.source_system for m in msgs)
    # one source address: the link's own socket, which the vehicle answers and streams to
    assert noting.sources == {("127.0.0.1", link.udp_socket().getsockname()[1])}
    # MAVLink sequence of the streamer's component: +1 per packet, no duplicate, no reordering
    seqs = [m.get_seq() for m in msgs]
    assert all((b - a) % 256 == 1 for a, b in itertools.pairwise(seqs)), seqs[:20]
    # stamped on the link's clock, each setpoint later than the one before
    stamps = [m.time_boot_ms for m in pos]
    assert all(b > a for a, b in itertools.pairwise(stamps))
    assert abs(stamps[0] - (time.monotonic() - link.start_monotonic_s) * 1000) < 60_000


def test_stream_process_fly_samples_the_trajectory_at_each_stamp(streaming: Any) -> None:
    _link, stream, vehicle, _ = streaming()
    traj = parse_trajectory(CLIMB_CSV, "csv", name="climb")
    stream.fly(traj)
    wait_for(lambda: len(setpoints(vehicle)) >= 50, 120.0, "setpoints at the vehicle")
    stream.stop()
    pos = setpoints(vehicle)
    t0 = pos[0].time_boot_ms
    for m in pos:
        t = min((m.time_boot_ms - t0) / 1000.0, traj.duration_s)
        # the stamp is in ms: the climb moves 0.15 m/s at most, 0.15 mm per ms
        expected = frames.enu_to_ned(traj.sample(t).position_m)
        np.testing.assert_allclose([m.x, m.y, m.z], expected, atol=3e-4)


def test_stream_process_signed_frames_verify_at_a_signing_vehicle(streaming: Any) -> None:
    _link, stream, vehicle, _ = streaming(signing_key=KEY)
    stream.hold(parse_trajectory(CLIMB_CSV, "csv", name="climb").sample(0.0))
    wait_for(lambda: len(setpoints(vehicle)) >= 50, 120.0, "signed setpoints at the vehicle")
    stream.stop()
    # the link's own frames (heartbeats: link id 0) and the streamer's (link id 1) both pass
    assert SigningCounters(vehicle.mav).refused == 0
    assert any(m.get_type() == "HEARTBEAT" for m in vehicle.received)


def test_stream_process_without_lease_renewal_stops_by_itself(streaming: Any) -> None:
    """A parent that stops supervising (frozen, or its thread gone) must not keep the vehicle
    flying: the child stops after its lease."""
    _, stream, vehicle, _ = streaming()
    stream.hold(parse_trajectory(CLIMB_CSV, "csv", name="climb").sample(0.0))
    wait_for(lambda: len(setpoints(vehicle)) > 0, 120.0, "setpoints at the vehicle")
    stopped_at = wait_stream_stopped(vehicle)
    assert stream.alive() and stream.sent_count() >= stopped_at > 0


def _executor_server(gcs_port: int, tmp_path: Path, **overrides: Any) -> GcsServer:
    settings = make_settings(tmp_path / "gcs", gcs_port, link_lost_after_s=0.5, **overrides)
    return GcsServer(settings).start()


def _fly(c: Any) -> None:
    assert c.post("/api/commands/arm", headers=AUTH).status_code == 200
    wait_for(lambda: c.get("/api/state").json()["armed"], 10.0, "armed")
    r = c.post("/api/trajectories", headers=AUTH, files={"file": ("c.csv", CLIMB_CSV.encode())})
    assert r.status_code == 201, r.text
    r = c.post(f"/api/trajectories/{r.json()['id']}/execute", headers=AUTH)
    assert r.status_code == 200, r.text


def test_executor_stream_process_flies_to_the_end_then_holds_and_stops(
    gcs_port: int, tmp_path: Path
) -> None:
    vehicle, _ = noting_vehicle(gcs_port)
    server = _executor_server(gcs_port, tmp_path)
    try:
        server.wait_link("connected", 15.0)
        with server.client() as c:
            _fly(c)
            executor = wait_for(
                lambda: (e := c.get("/api/executor").json())["state"] != "running" and e,
                90.0,
                "the trajectory's end",
            )
            assert executor["state"] == "done", executor["message"]
            assert server.services.executor.setpoints_sent > 0
        stopped_at = wait_stream_stopped(vehicle)
        streamer = [m for m in setpoints(vehicle) if m.get_srcComponent() == STREAMER_COMPONENT_ID]
        assert len(streamer) == stopped_at  # all of them from the stream process
        # the last setpoints are the climb's end, -1.8 m in NED
        assert streamer[-1].z == pytest.approx(-1.8, abs=1e-6)
    finally:
        server.stop()
        vehicle.stop()


def test_executor_stream_process_stops_on_abort_and_on_link_loss(
    gcs_port: int, tmp_path: Path
) -> None:
    vehicle, _ = noting_vehicle(gcs_port)
    server = _executor_server(gcs_port, tmp_path)
    try:
        server.wait_link("connected", 15.0)
        with server.client() as c:
            _fly(c)
            wait_for(lambda: len(setpoints(vehicle)) > 0, 120.0, "the stream")
            r = c.post("/api/executor/abort", headers=AUTH)
            assert r.status_code == 200, r.text
            assert r.json()["state"] == "aborted"
            wait_stream_stopped(vehicle)

            r = c.post("/api/trajectories/hover/execute", headers=AUTH)
            assert r.status_code == 200, r.text
            before = len(setpoints(vehicle))
            wait_for(lambda: len(setpoints(vehicle)) > before, 60.0, "the second stream")
            vehicle.pause()  # silent: the link reads lost after 0.5 s, the stream stops
            executor = wait_for(
                lambda: (e := c.get("/api/executor").json())["state"] != "running" and e,
                30.0,
                "the executor's end on link loss",
            )
            assert executor["state"] == "failed" and "link lost" in executor["message"]
            wait_stream_stopped(vehicle)  # the paused peer still reads what arrives
    finally:
        server.stop()
        vehicle.stop()


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    with open(f"/proc/{pid}/stat") as f:  # a zombie has exited
        return f.read().rsplit(")", 1)[1].split()[0] == "Z"


def test_stream_process_gone_after_shutdown(gcs_port: int, tmp_path: Path) -> None:
    vehicle, _ = noting_vehicle(gcs_port)
    server = _executor_server(gcs_port, tmp_path)
    try:
        server.wait_link("connected", 15.0)
        with server.client() as c:
            _fly(c)
            wait_for(lambda: len(setpoints(vehicle)) > 0, 120.0, "the stream")
        pid = server.services.setpoint_stream.pid
        assert pid is not None and not _gone(pid)
    finally:
        server.stop()
        vehicle.stop()
    wait_for(lambda: _gone(pid), 30.0, "the stream process's end")


PARENT = textwrap.dedent(
    """
    import asyncio, sys, time
    from voliro_core.trajectory import parse_trajectory
    from voliro_gcs.link import MavlinkLink
    from voliro_gcs.link.setpoint_process import SetpointStreamProcess

    async def main() -> None:
        link = MavlinkLink(f"udpin://127.0.0.1:{sys.argv[1]}")
        await link.start()
        await link.wait_connected(30.0)
        stream = SetpointStreamProcess(link, 250.0)
        csv = "t,x,y,z,qw,qx,qy,qz\\n0,2,1,1.5,1,0,0,0\\n2.0,2,1,1.8,1,0,0,0\\n"
        stream.hold(parse_trajectory(csv, "csv", name="c").sample(0.0))
        print(stream.pid, flush=True)
        while True:  # supervising until killed
            stream.renew()
            await asyncio.sleep(0.1)

    asyncio.run(main())
    """
)


def test_stream_process_exits_when_its_parent_is_killed(gcs_port: int, tmp_path: Path) -> None:
    vehicle, _ = noting_vehicle(gcs_port)
    script = tmp_path / "parent.py"
    script.write_text(PARENT)
    parent = subprocess.Popen(
        [sys.executable, str(script), str(gcs_port)], stdout=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout is not None
        child = int(parent.stdout.readline())
        wait_for(lambda: len(setpoints(vehicle)) > 0, 120.0, "the stream")
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait(10.0)
        wait_for(lambda: _gone(child), 30.0, "the stream process's end after kill -9")
        wait_stream_stopped(vehicle)
    finally:
        if parent.poll() is None:
            parent.kill()
        vehicle.stop()
