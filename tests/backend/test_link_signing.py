"""MAVLink 2 signing on the link, over real UDP: with the PX4-like test peer signing, and end to
end with `voliro-sim run` and the ground-station app both given the key (a signed flight).

With signing on, unsigned and wrongly signed frames are refused and counted on our side, and
the simulator refuses them on its side; the key never appears in the API's output.
"""

from __future__ import annotations

import asyncio
import socket
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import AUTH
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for, wait_for_async
from voliro_core.mavlink.signing import enable_signing, parse_signing_key
from voliro_core.model import VehicleModel
from voliro_gcs.link import LinkTimeoutError, MavlinkLink, parse_link_url
from voliro_gcs.link.dialect import DIALECT, make_mav

mavlink: Any = DIALECT
MODEL = VehicleModel.default()
PASSPHRASE = "voliro test passphrase"
KEY = parse_signing_key(PASSPHRASE)
WRONG_KEY = parse_signing_key("not the passphrase")
API_OUTPUTS = ("/api/link/components", "/api/health", "/api/state", "/api/openapi.json")
SILENCE_WINDOW_S = 3.0  # the simulator answers a PARAM_REQUEST_READ within milliseconds


class RawSender:
    """A UDP socket of its own sending MAVLink 2 as system 1 component 1, signed with ``key``
    or unsigned."""

    def __init__(self, to: tuple[str, int], key: bytes | None = None) -> None:
        self.to = to
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.mav = make_mav(None, 1, 1)
        if key is not None:
            enable_signing(self.mav, key)

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.to)
        self.mav.seq = (self.mav.seq + 1) % 256

    def heartbeat(self) -> None:
        self.send(mavlink.MAVLink_heartbeat_message(29, 12, 129, 0, 4, 3))

    def received_types(self) -> list[str]:
        parser = make_mav(None, 255, 190)
        out: list[str] = []
        while True:
            try:
                data, source = self.sock.recvfrom(65535)
            except BlockingIOError:
                return out
            if source == self.to:  # not another process's traffic to a reused port
                out += [m.get_type() for m in parser.parse_buffer(data) or []]

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
async def signed(gcs_port: int) -> AsyncIterator[tuple[MavlinkLink, FakeVehicle]]:
    vehicle = FakeVehicle(gcs_port, signing_key=KEY).start()
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL, signing_key=KEY)
    await link.start()
    try:
        await link.wait_connected(5.0)
        yield link, vehicle
    finally:
        await link.stop()
        vehicle.stop()


async def test_link_signed_vehicle_connects_and_answers_commands(
    signed: tuple[MavlinkLink, FakeVehicle],
) -> None:
    link, vehicle = signed
    ack = await link.arm()
    assert ack.accepted and vehicle.armed
    await wait_for_async(lambda: link.state.armed, 3.0, "armed in the state")
    assert all(m._signed for m in list(vehicle.received)), "everything we sent was signed"


async def test_link_signing_refuses_and_counts_unsigned_and_wrongly_signed_frames(
    signed: tuple[MavlinkLink, FakeVehicle], gcs_port: int
) -> None:
    link, _ = signed
    counters = link.signing_counters
    assert counters is not None
    unsigned = RawSender(("127.0.0.1", gcs_port))
    wrong = RawSender(("127.0.0.1", gcs_port), WRONG_KEY)
    try:
        for _ in range(5):
            unsigned.heartbeat()
            wrong.heartbeat()
        await wait_for_async(
            lambda: counters.unsigned >= 5 and counters.bad_signature >= 5, 5.0, "the refusals"
        )
        # refused frames make no one a component, and nothing is sent to them
        assert [c.system_id for c, _ in link.component_list()] == [1]
        await asyncio.sleep(SILENCE_WINDOW_S)
        assert unsigned.received_types() == [] and wrong.received_types() == []
    finally:
        unsigned.close()
        wrong.close()


async def test_link_with_the_wrong_key_never_connects_to_a_signed_vehicle(gcs_port: int) -> None:
    vehicle = FakeVehicle(gcs_port, signing_key=KEY).start()
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL, signing_key=WRONG_KEY)
    await link.start()
    try:
        with pytest.raises(LinkTimeoutError):
            await link.wait_connected(2.0)
        assert link.signing_counters is not None and link.signing_counters.bad_signature > 0
    finally:
        await link.stop()
        vehicle.stop()


@pytest.mark.slow
def test_link_signed_flight_end_to_end_with_the_simulator(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")
    from _support.sim_flight import sim_and_gcs, take_off

    monkeypatch.setenv("VOLIRO_SIM_SIGNING_KEY", PASSPHRASE)  # the simulator's key
    with sim_and_gcs(tmp_path, signing_key=PASSPHRASE) as (gcs, _sim), gcs.client() as c:
        take_off(c)  # arm, take-off and hover: commands and telemetry, all signed
        link = gcs.services.link
        vehicle_address = link.vehicle_address
        assert vehicle_address is not None
        # our side: an unsigned spoofer is refused and counted, shown in the API
        spoofer = RawSender(("127.0.0.1", parse_link_url(gcs.settings.link).port))
        # the simulator's side: unsigned requests get no answer, signed ones do
        unsigned = RawSender(vehicle_address)
        signed_peer = RawSender(vehicle_address, KEY)
        try:
            for _ in range(5):
                spoofer.heartbeat()

            def refusals_shown() -> dict[str, Any] | None:
                body: dict[str, Any] = c.get("/api/link/components").json()
                return body if body["refused_unsigned"] >= 5 else None

            body = wait_for(refusals_shown, 10.0, "the unsigned spoofer counted in the API")
            assert body["signing"] is True
            assert [x["pinned"] for x in body["components"]].count(True) == 1
            request = mavlink.MAVLink_param_request_read_message(1, 1, b"COM_OF_LOSS_T", -1)
            signed_peer.send(request)
            wait_for(
                lambda: "PARAM_VALUE" in signed_peer.received_types(),
                10.0,
                "the simulator's answer to a signed request",
            )
            unsigned.send(request)
            time.sleep(SILENCE_WINDOW_S)
            assert "PARAM_VALUE" not in unsigned.received_types()
            # the key is nowhere in what the API serves
            texts = [c.get(path, headers=AUTH).text for path in API_OUTPUTS]
            for secret in (PASSPHRASE, KEY.hex()):
                assert all(secret not in t for t in texts)
        finally:
            spoofer.close()
            unsigned.close()
            signed_peer.close()
