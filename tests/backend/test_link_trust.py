"""Whom the link trusts: the pinned vehicle only, over real UDP from other source ports.

The vehicle is ``FakeVehicle`` (PX4-like, system 1 component 1); the others are raw UDP
sockets on their own ports speaking real MAVLink 2: a companion computer (component 191,
autopilot INVALID), spoofers with the vehicle's ids, a second autopilot system, 3,000 senders.
"Receives nothing" checks are absence checks over a generous window: our heartbeat is 1 Hz
and every reply we could send goes out within milliseconds, so 3 s of silence is a result.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import AsyncIterator, Iterator
from typing import Any

import numpy as np
import pytest
from _support.ports import free_udp_port
from _support.px4_peers import ARMED_FLAG, CUSTOM_MODE_FLAG, FakeVehicle
from _support.waiting import wait_for_async
from voliro_core.mavlink.px4 import MAV_AUTOPILOT_PX4, MAV_TYPE_DODECAROTOR, MainMode
from voliro_core.mavlink.px4 import encode_custom_mode as px4_mode
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.components import MAX_COMPONENTS
from voliro_gcs.link.dialect import DIALECT, make_mav

mavlink: Any = DIALECT
MODEL = VehicleModel.default()
MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_COMP_ID_ONBOARD_COMPUTER = 191
MAV_AUTOPILOT_INVALID = 8
ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM
ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
OFFBOARD_CUSTOM_MODE = px4_mode(MainMode.OFFBOARD)
SILENCE_WINDOW_S = 3.0  # three of our heartbeat periods
MANY_SENDERS = 3000
SENDER_BATCH = 100
SETPOINT = "SET_ATTITUDE_TARGET"
HOVER = Setpoint.hold(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0, 0.0]))


class Peer:
    """A MAVLink sender on its own UDP port (``system``/``component`` in its frames)."""

    def __init__(self, gcs_port: int, system: int = 1, component: int = 1) -> None:
        self.gcs = ("127.0.0.1", gcs_port)
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = make_mav(None, system, component)
        self.sent = 0

    @property
    def address(self) -> str:
        return f"127.0.0.1:{self.sock.getsockname()[1]}"

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.gcs)
        self.mav.seq = (self.mav.seq + 1) % 256
        self.sent += 1

    def heartbeat(self, mav_type: int, autopilot: int, base_mode: int, custom_mode: int) -> None:
        hb = mavlink.MAVLink_heartbeat_message(mav_type, autopilot, base_mode, custom_mode, 4, 3)
        self.send(hb)

    def received(self) -> list[bytes]:
        """Datagrams from the ground station's port (others' traffic to a port this socket
        happens to reuse is not ours)."""
        out: list[bytes] = []
        while True:
            try:
                data, source = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out
            if source == self.gcs:
                out.append(data)

    def close(self) -> None:
        self.sock.close()


def spoof_armed_offboard(peer: Peer) -> None:
    """A HEARTBEAT as the vehicle would send it armed in OFFBOARD."""
    peer.heartbeat(
        MAV_TYPE_DODECAROTOR, MAV_AUTOPILOT_PX4, CUSTOM_MODE_FLAG | ARMED_FLAG, OFFBOARD_CUSTOM_MODE
    )


def components(link: MavlinkLink) -> dict[tuple[int, int, str], Any]:
    return {
        (c.system_id, c.component_id, f"{c.address[0]}:{c.address[1]}"): (c, pinned)
        for c, pinned in link.component_list()
    }


def heard(link: MavlinkLink, peer: Peer, system: int, component: int) -> int:
    """Messages the link counted from ``peer`` under these ids."""
    entry = components(link).get((system, component, peer.address))
    return entry[0].messages if entry is not None else 0


@pytest.fixture
def peers(gcs_port: int) -> Iterator[Any]:
    made: list[Peer] = []

    def make(system: int = 1, component: int = 1) -> Peer:
        peer = Peer(gcs_port, system, component)
        made.append(peer)
        return peer

    yield make
    for peer in made:
        peer.close()


@pytest.fixture
async def link(gcs_port: int, fake_vehicle: FakeVehicle) -> AsyncIterator[MavlinkLink]:
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    await lk.start()
    await lk.wait_connected(5.0)
    await wait_for_async(lambda: lk.state.mode == "HOLD", 3.0, "the vehicle's mode")
    yield lk
    await lk.stop()


async def test_link_companion_heartbeat_does_not_change_armed_or_mode(
    link: MavlinkLink, fake_vehicle: FakeVehicle, peers: Any
) -> None:
    fake_vehicle.armed = True
    await wait_for_async(lambda: link.state.armed, 3.0, "the vehicle armed")
    companion = peers(1, MAV_COMP_ID_ONBOARD_COMPUTER)
    for _ in range(20):  # MAVROS and most companion stacks send exactly this
        companion.heartbeat(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0)
    await wait_for_async(
        lambda: heard(link, companion, 1, MAV_COMP_ID_ONBOARD_COMPUTER) == 20,
        5.0,
        "the companion's heartbeats counted",
    )
    assert link.state.armed and link.state.mode == "HOLD"
    entry, pinned = components(link)[(1, MAV_COMP_ID_ONBOARD_COMPUTER, companion.address)]
    assert not pinned and entry.mav_type == MAV_TYPE_ONBOARD_CONTROLLER
    assert link.target() == (1, 1)


async def test_link_spoofed_heartbeat_from_another_port_is_listed_not_applied(
    link: MavlinkLink, peers: Any
) -> None:
    seen: list[tuple[int, int, bool]] = []
    link.add_listener(
        lambda m, _t: seen.append((m.get_srcSystem(), m.get_srcComponent(), link.from_vehicle(m)))
    )
    spoofer = peers(1, 1)
    for _ in range(20):
        spoof_armed_offboard(spoofer)
    await wait_for_async(
        lambda: seen.count((1, 1, False)) == 20 and (1, 1, True) in seen,
        5.0,
        "the spoofer's heartbeats and the vehicle's messages at the listener",
    )
    assert not link.state.armed and link.state.mode == "HOLD"
    listed = components(link)
    assert listed[(1, 1, spoofer.address)][1] is False  # listed, not the vehicle
    assert sum(pinned for _, pinned in listed.values()) == 1
    # the recorder's listeners still get its raw traffic, marked as not the vehicle's


async def test_link_spoofed_command_ack_does_not_accept_a_refused_arm(
    link: MavlinkLink, fake_vehicle: FakeVehicle, peers: Any
) -> None:
    fake_vehicle.refuse_arm_reason = "Arming denied: spoof test"
    spoofer = peers(1, 1)
    stop = asyncio.Event()

    async def flood_acks() -> None:
        while not stop.is_set():
            spoofer.send(
                mavlink.MAVLink_command_ack_message(ARM, ACCEPTED, 0, 0, 255, 190)
            )
            await asyncio.sleep(0.001)

    flood = asyncio.ensure_future(flood_acks())
    try:
        await wait_for_async(lambda: heard(link, spoofer, 1, 1) > 10, 5.0, "spoofed ACKs flowing")
        ack = await link.arm()
    finally:
        stop.set()
        await flood
    assert not ack.accepted and ack.result == mavlink.MAV_RESULT_DENIED
    assert not link.state.armed


async def test_link_spoofer_receives_nothing_from_us(link: MavlinkLink, peers: Any) -> None:
    spoofer = peers(1, 1)
    spoof_armed_offboard(spoofer)
    await wait_for_async(lambda: heard(link, spoofer, 1, 1) == 1, 5.0, "the spoofer heard")
    link.send_setpoint_6dof(HOVER)
    await asyncio.sleep(SILENCE_WINDOW_S)
    assert spoofer.received() == []


async def test_link_sends_nothing_before_a_vehicle_is_pinned(gcs_port: int, peers: Any) -> None:
    ground = peers(255, 190)  # another GCS: not a vehicle candidate
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    await lk.start()
    try:
        ground.heartbeat(mavlink.MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0)
        await wait_for_async(lambda: heard(lk, ground, 255, 190) == 1, 5.0, "the GCS heard")
        await asyncio.sleep(SILENCE_WINDOW_S)
        assert ground.received() == [] and lk.link_state == "waiting"
    finally:
        await lk.stop()


async def test_link_3000_senders_subscribe_no_one_and_the_vehicle_keeps_its_link(
    link: MavlinkLink, fake_vehicle: FakeVehicle, gcs_port: int
) -> None:
    """3,000 source ports (3,000 sockets open at once, so the ports are distinct), each one
    spoofed vehicle HEARTBEAT: none hears anything back, the table stays bounded, the vehicle
    keeps its link and gets its setpoints."""
    senders: list[Peer] = []

    def senders_heard() -> int:
        return link.components.forgotten + len(link.component_list()) - 1  # the vehicle

    try:
        # in batches the kernel's receive buffer holds (a burst of 3,000 could be dropped)
        for first in range(0, MANY_SENDERS, SENDER_BATCH):
            for _ in range(SENDER_BATCH):
                peer = Peer(gcs_port, 1, 1)
                senders.append(peer)
                spoof_armed_offboard(peer)
            await wait_for_async(
                lambda n=first + SENDER_BATCH: senders_heard() >= n, 10.0, "the senders counted"
            )
        assert len({p.address for p in senders}) == MANY_SENDERS
        assert len(link.component_list()) <= MAX_COMPONENTS
        await wait_for_async(lambda: link.link_state == "connected", 10.0, "the link connected")
        assert link.target() == (1, 1) and not link.state.armed

        def setpoints() -> int:
            return sum(1 for m in list(fake_vehicle.received) if m.get_type() == SETPOINT)

        before = setpoints()
        for _ in range(50):
            link.send_setpoint_6dof(HOVER)
        await wait_for_async(
            lambda: setpoints() >= before + 50,
            10.0,
            "the vehicle's setpoints",
        )
        await asyncio.sleep(SILENCE_WINDOW_S)
        assert [p.address for p in senders if p.received()] == []
    finally:
        for p in senders:
            p.close()


async def test_link_configured_system_id_wins_the_startup_race_with_a_second_system(
    gcs_port: int, peers: Any
) -> None:
    other = peers(2, 1)  # a second autopilot, heard before the vehicle
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL, vehicle_system_id=1)
    await lk.start()
    vehicle: FakeVehicle | None = None
    try:
        for _ in range(50):
            spoof_armed_offboard(other)
        await wait_for_async(lambda: heard(lk, other, 2, 1) == 50, 5.0, "system 2 heard")
        assert lk.link_state == "waiting" and lk.target_system is None
        vehicle = FakeVehicle(gcs_port).start()
        await lk.wait_connected(5.0)
        for _ in range(50):
            spoof_armed_offboard(other)
        await wait_for_async(lambda: heard(lk, other, 2, 1) == 100, 5.0, "system 2 heard again")
        assert lk.target() == (1, 1) and not lk.state.armed
        assert other.received() == []
    finally:
        await lk.stop()
        if vehicle is not None:
            vehicle.stop()


async def test_link_a_second_system_flooding_heartbeats_never_replaces_the_pinned_vehicle(
    link: MavlinkLink, peers: Any
) -> None:
    other = peers(2, 1)
    for _ in range(500):
        spoof_armed_offboard(other)
    await wait_for_async(lambda: heard(link, other, 2, 1) == 500, 10.0, "system 2 heard")
    assert link.target() == (1, 1) and link.link_state == "connected"
    assert not link.state.armed


async def test_link_reselects_the_first_autopilot_only_after_loss(
    link: MavlinkLink, fake_vehicle: FakeVehicle, gcs_port: int, peers: Any
) -> None:
    second = FakeVehicle(gcs_port, system_id=3)
    second.armed = True
    second.start()
    try:
        # while the first vehicle talks, the second is only listed
        await wait_for_async(
            lambda: any(c.system_id == 3 for c, _ in link.component_list()), 5.0, "system 3 heard"
        )
        assert link.target() == (1, 1)
        fake_vehicle.pause()
        await wait_for_async(lambda: link.link_state != "connected", 5.0, "the link lost")
        await wait_for_async(lambda: link.link_state == "connected", 5.0, "a vehicle again")
        assert link.target() == (3, 1)
        await wait_for_async(lambda: link.state.armed, 3.0, "the new vehicle's state")
        await wait_for_async(
            lambda: any(m.get_type() == "HEARTBEAT" for m in list(second.received)),
            5.0,
            "our heartbeat at the new vehicle",
        )
    finally:
        second.stop()


async def test_link_with_a_configured_system_id_never_selects_another_after_loss(
    gcs_port: int, fake_vehicle: FakeVehicle, peers: Any
) -> None:
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL, vehicle_system_id=1)
    await lk.start()
    try:
        await lk.wait_connected(5.0)
        fake_vehicle.pause()
        await wait_for_async(lambda: lk.link_state == "lost", 5.0, "the link lost")
        other = peers(2, 1)
        for _ in range(50):
            spoof_armed_offboard(other)
        await wait_for_async(lambda: heard(lk, other, 2, 1) == 50, 5.0, "system 2 heard")
        assert lk.link_state == "lost" and lk.target() == (1, 1)
        fake_vehicle.resume()
        await wait_for_async(lambda: lk.link_state == "connected", 5.0, "the vehicle back")
        assert lk.target() == (1, 1)
    finally:
        await lk.stop()


async def test_link_forward_output_gets_the_vehicles_messages_only(
    gcs_port: int, fake_vehicle: FakeVehicle, peers: Any
) -> None:
    qgc = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    qgc.bind(("127.0.0.1", free_udp_port()))
    qgc.settimeout(0.2)
    lk = MavlinkLink(
        f"udpin://127.0.0.1:{gcs_port}",
        MODEL,
        forward=[f"udpout://127.0.0.1:{qgc.getsockname()[1]}"],
    )
    spoofer = peers(1, MAV_COMP_ID_ONBOARD_COMPUTER)
    await lk.start()
    try:
        await lk.wait_connected(5.0)
        parser = make_mav(None, 255, 190)
        got: list[Any] = []
        deadline = time.monotonic() + 10.0
        while len(got) < 200 and time.monotonic() < deadline:
            spoofer.heartbeat(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0)
            try:
                data = await asyncio.to_thread(qgc.recv, 65535)
            except TimeoutError:
                continue
            got.extend(parser.parse_buffer(data) or [])
        types = {m.get_type() for m in got}
        assert {"HEARTBEAT", "LOCAL_POSITION_NED"} <= types
        assert {(m.get_srcSystem(), m.get_srcComponent()) for m in got} == {(1, 1)}
        assert heard(lk, spoofer, 1, MAV_COMP_ID_ONBOARD_COMPUTER) > 0
    finally:
        await lk.stop()
        qgc.close()


async def test_link_starved_receive_thread_is_not_a_lost_link(
    link: MavlinkLink, fake_vehicle: FakeVehicle
) -> None:
    """The receive thread held up for twice ``lost_after_s`` (a loaded machine, a long GIL
    hold; here: a slow listener) while the vehicle goes on talking: what it sent waits in the
    socket, so the link never reads "lost" (the socket is drained before silence counts)."""
    import threading

    changes: list[tuple[str, str]] = []
    link.add_link_listener(lambda old, new: changes.append((old, new)))
    held = threading.Event()

    def slow_once(_msg: Any, _t_ns: int) -> None:
        if not held.is_set():
            held.set()
            time.sleep(2 * link.lost_after_s)

    link.add_listener(slow_once)
    try:
        await wait_for_async(held.is_set, 5.0, "the receive thread held")
        n = link.messages_received
        await wait_for_async(lambda: link.messages_received > n + 10, 20.0, "reading again")
    finally:
        link.remove_listener(slow_once)
    assert changes == [] and link.link_state == "connected"
