"""The vehicle's messages (STATUSTEXT, MAVLink 2 chunks reassembled) and its clock rate:
through the link from a pymavlink peer over real UDP, into the MCAP as foxglove.Log (read
back with the official mcap reader), out of GET /api/messages; a vehicle whose clock runs at
half speed is warned about and its trajectories refused."""

from __future__ import annotations

import json
import time
from collections.abc import AsyncIterator, Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.waiting import wait_for, wait_for_async
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import make_mav
from voliro_gcs.recorder import FlightRecorder, schemas
from voliro_gcs.state import VehicleStateTracker
from voliro_gcs.state.clock import REFUSE_RATE, SLOW_RATE
from voliro_gcs.state.messages import CHUNK_TIMEOUT_S, MISSING

MODEL = VehicleModel.default()
MAV_SEVERITY_CRITICAL = 2
MAV_SEVERITY_WARNING = 4
MAV_SEVERITY_INFO = 6
FOXGLOVE_LOG_FATAL = 5
FOXGLOVE_LOG_WARNING = 3
# 130 bytes of UTF-8 with a two-byte character across the first chunk boundary (byte 49-50)
LONG_TEXT = "Preflight Fail: " + "x" * 33 + "é" + " then the rest of a long refusal reason, " + (
    "which goes on past a hundred bytes to a third chunk"
)


@pytest.fixture
async def link(gcs_port: int) -> AsyncIterator[MavlinkLink]:
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    await lk.start()
    yield lk
    await lk.stop()


def texts(link: MavlinkLink) -> list[str]:
    return [m.text for m in link.state.messages.since(0)]


async def test_messages_chunked_statustext_reassembled_over_udp(
    link: MavlinkLink, vehicle_factory: Callable[..., Any]
) -> None:
    peer = vehicle_factory()
    await link.wait_connected(10.0)
    assert len(LONG_TEXT.encode()) > 100 and LONG_TEXT.encode()[49:51] == "é".encode()
    peer.send_statustext_chunks(LONG_TEXT, MAV_SEVERITY_CRITICAL, text_id=7)
    peer.send(make_mav(None, 1, 1).statustext_encode(MAV_SEVERITY_INFO, b"Landing detected"))
    await wait_for_async(lambda: len(texts(link)) >= 2, 30.0, "two vehicle messages")
    first, second = link.state.messages.since(0)
    assert first.text == LONG_TEXT  # one message, the split UTF-8 character whole
    assert (first.severity, first.severity_name, first.incomplete) == (2, "critical", False)
    assert second.text == "Landing detected" and second.seq == first.seq + 1
    assert [m.text for m in link.state.messages.since(first.seq)] == ["Landing detected"]


async def test_messages_missing_chunks_time_out_marked_incomplete(
    link: MavlinkLink, vehicle_factory: Callable[..., Any]
) -> None:
    peer = vehicle_factory()
    await link.wait_connected(10.0)
    # chunk 1 of 3 lost: the last chunk (with its NUL) completes the message with a gap
    peer.send_statustext_chunks(LONG_TEXT, MAV_SEVERITY_WARNING, text_id=9, skip=frozenset({1}))
    # the last chunk lost: nothing ends the message, the timeout emits what came
    peer.send_statustext_chunks(LONG_TEXT, MAV_SEVERITY_WARNING, text_id=10, skip=frozenset({2}))
    sent_s = time.monotonic()
    await wait_for_async(lambda: len(texts(link)) >= 2, 30.0, "both incomplete messages")
    gap, cut = link.state.messages.since(0)
    data = LONG_TEXT.encode()
    assert gap.incomplete and gap.text == (
        data[:50].decode("utf-8", "replace") + MISSING + data[100:].decode()
    ).strip()
    assert cut.incomplete and cut.text == data[:100].decode() + MISSING.rstrip()
    assert time.monotonic() - sent_s >= CHUNK_TIMEOUT_S  # not before the timeout


def test_messages_recorded_as_foxglove_log_read_back_with_mcap_reader(
    catalog: Any, tmp_path: Path
) -> None:
    enc = make_mav(None, 1, 1)
    tracker = VehicleStateTracker(MODEL)
    recorder = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    recorder.tracker = tracker
    flight_id = recorder.start()
    data = LONG_TEXT.encode()
    msgs = [enc.attitude_encode(1234, 0, 0, 0, 0, 0, 0)]
    msgs += [enc.statustext_encode(2, data[k : k + 50], 3, k // 50) for k in range(0, 150, 50)]
    msgs.append(enc.statustext_encode(4, b"Low battery: 15% remaining"))
    decode = FrameDecoder(make_mav(None, 255, 190)).decode
    for msg in msgs:
        for m in decode(bytes(msg.pack(enc))):
            tracker.apply(m)
            recorder.on_message(m, time.monotonic_ns())
    recorder.stop()
    logs = []
    with open(catalog.path_of(flight_id), "rb") as f:
        for schema, _, message in make_reader(f).iter_messages(topics=[schemas.TOPIC_LOG]):
            assert schema is not None and schema.name == "foxglove.Log"
            logs.append((json.loads(message.data), message.publish_time))
    assert [(r["message"], r["level"]) for r, _ in logs] == [
        (LONG_TEXT, FOXGLOVE_LOG_FATAL),  # MAV_SEVERITY_CRITICAL
        ("Low battery: 15% remaining", FOXGLOVE_LOG_WARNING),
    ]
    assert all(pub == 1234 * 1_000_000 for _, pub in logs)  # the vehicle's boot time


# ---------------------------------------------------------------------- through the API
@pytest.fixture(scope="module")
def module_port() -> int:
    return free_udp_port()


@pytest.fixture(scope="module")
def gcs(module_port: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    server = GcsServer(
        make_settings(
            tmp_path_factory.mktemp("gcs-data"), module_port, min_vehicle_clock_rate=REFUSE_RATE
        )
    ).start()
    yield server
    server.stop()


@pytest.fixture
def gcs_port(module_port: int) -> int:
    return module_port


def test_messages_api_pages_with_since_and_frames_carry_the_latest(
    gcs: GcsServer, client: httpx.Client, vehicle_factory: Callable[..., Any]
) -> None:
    peer = vehicle_factory()
    gcs.wait_vehicle(peer)
    start = client.get("/api/state").json()["messages_seq"]
    for k in range(7):
        peer.send(make_mav(None, 1, 1).statustext_encode(MAV_SEVERITY_INFO, f"text {k}".encode()))
    wait_for(
        lambda: client.get("/api/state").json()["messages_seq"] >= start + 7, 30.0, "7 messages"
    )
    got = client.get("/api/messages", params={"since": start}).json()
    assert [m["text"] for m in got] == [f"text {k}" for k in range(7)]
    assert client.get("/api/messages", params={"since": start, "limit": 2}).json() == got[-2:]
    frame = client.get("/api/state").json()
    assert [m["text"] for m in frame["messages"]] == [f"text {k}" for k in range(2, 7)]
    assert client.get("/api/messages", params={"since": -1}).status_code == 422


def test_clock_at_half_speed_warned_and_trajectory_refused(
    gcs: GcsServer, client: httpx.Client, vehicle_factory: Callable[..., Any]
) -> None:
    peer = vehicle_factory(clock_rate=0.5)
    gcs.wait_vehicle(peer)

    def clock() -> dict[str, Any]:
        body: dict[str, Any] = client.get("/api/state").json()["clock"]
        return body

    wait_for(lambda: clock()["rate"] is not None, 60.0, "a measured clock rate")
    c = clock()
    assert c["rate"] < SLOW_RATE and c["rate"] < REFUSE_RATE
    assert c["rate"] == pytest.approx(0.5, abs=0.1)
    assert c["behind"] and "0.5" in c["warning"] and "falling behind" in c["warning"]
    assert client.post("/api/commands/arm", headers=AUTH).status_code == 200
    wait_for(lambda: client.get("/api/state").json()["armed"], 30.0, "armed")
    r = client.post("/api/trajectories/hover/execute", headers=AUTH)
    assert r.status_code == 409, r.text
    assert "refused" in r.json()["detail"] and "falling behind" in r.json()["detail"]
    # the flight time counts the vehicle's seconds since it armed
    state = client.get("/api/state").json()
    assert state["armed_since_unix_s"] is not None and state["flight_time_s"] >= 0.0
