"""FlightRecorder over a real link: arm-to-disarm files, topics, schemas, counts, link gaps."""

from __future__ import annotations

import asyncio
import itertools
import json
import time
from collections import Counter
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from _support.waiting import wait_for_async
from mcap.reader import make_reader
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.link import MavlinkLink
from voliro_gcs.link.dialect import make_mav
from voliro_gcs.recorder import FlightRecorder, schemas

MODEL = VehicleModel.default()
TYPED_TOPICS = {
    "/tf", "/vehicle/pose", "/vehicle/setpoint", "/vehicle/twist", "/vehicle/rotors",
    "/vehicle/tilt", "/vehicle/wrench", "/vehicle/battery", "/vehicle/mode",
}  # fmt: skip


def _read(path: Path) -> tuple[Any, list[tuple[Any, Any, Any]], dict[str, dict[str, str]]]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        messages = list(reader.iter_messages())
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    return summary, messages, metadata


@pytest.fixture
async def rig(gcs_port: int, fake_vehicle: Any, catalog: Any, tmp_path: Path) -> Any:
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    recorder = FlightRecorder(
        tmp_path / "flights", catalog, MODEL, params_provider=lambda: {"VX_TRAJ": 2}
    )
    recorder.attach(link)
    counted: Counter[str] = Counter()

    def count(msg: Any, _t: int) -> None:  # runs after the recorder's listener
        if recorder.active:
            counted[msg.get_type()] += 1

    link.add_listener(count)
    await link.start()
    await link.wait_connected(5.0)
    yield link, recorder, counted
    await link.stop()
    recorder.close()


async def test_recorder_arm_to_disarm_file_has_documented_topics_and_counts(
    rig: Any, catalog: Any
) -> None:
    link, recorder, counted = rig
    assert (await link.arm()).accepted
    await wait_for_async(lambda: recorder.active, 5.0, "a recording started")
    flight_id = recorder.flight_id
    recorder.set_trajectory("builtin:hover", "hover")
    await asyncio.sleep(1.5)
    assert (await link.disarm()).accepted
    await wait_for_async(lambda: not recorder.active, 5.0, "the recording closed")
    recorder.wait_idle()
    path = recorder.path_of(flight_id)
    summary, messages, metadata = _read(path)

    topics = {c.topic for c in summary.channels.values()}
    assert TYPED_TOPICS | {"/mavlink/raw"} <= topics
    assert all(t.startswith("/") for t in topics)
    names = {summary.schemas[c.schema_id].name for c in summary.channels.values() if c.schema_id}
    assert {
        "foxglove.FrameTransforms",
        "foxglove.PoseInFrame",
        "voliro.Rotors",
        "voliro.Tilt",
    } <= names
    assert {s.encoding for s in summary.schemas.values()} == {"jsonschema"}

    # every raw frame decodes, and the counts equal what the link received while recording
    dec = make_mav(None, 255, 190)
    raw_types: Counter[str] = Counter()
    seen_topics: Counter[str] = Counter()
    validators: dict[int, Any] = {}
    last_esc_batches = 0
    for schema, channel, message in messages:
        seen_topics[channel.topic] += 1
        if channel.topic == "/mavlink/raw":
            assert channel.message_encoding == "mavlink"
            for m in dec.parse_buffer(message.data) or []:
                raw_types[m.get_type()] += 1
                last_esc_batches += m.get_type() == "ESC_STATUS" and m.index == 8
            continue
        if schema.id not in validators:
            validators[schema.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
        validators[schema.id].validate(json.loads(message.data))
        assert message.publish_time >= 0 and message.log_time > 0
    assert raw_types == counted
    assert sum(raw_types.values()) > 500
    assert set(seen_topics) >= TYPED_TOPICS
    assert seen_topics["/vehicle/pose"] == counted["LOCAL_POSITION_NED"]
    assert seen_topics["/vehicle/rotors"] == last_esc_batches  # one sample per 12 ESCs

    # ENU pose in the file; world -> body -> arm_i transforms
    pose = next(json.loads(m.data) for _, c, m in messages if c.topic == "/vehicle/pose")
    assert pose["frame_id"] == "world"
    assert [pose["pose"]["position"][k] for k in "xyz"] == pytest.approx([2.0, 1.0, 1.5])
    children = [
        [t["child_frame_id"] for t in json.loads(m.data)["transforms"]]
        for _, c, m in messages
        if c.topic == "/tf"
    ]
    assert ["body"] in children  # world -> body at the pose rate
    assert [f"arm_{i}" for i in range(1, 7)] in children  # body -> arm_i when the tilts move

    assert {"flight", "software", "vehicle_config", "parameters", "trajectory"} <= set(metadata)
    assert json.loads(metadata["vehicle_config"]["toml_tables_json"])["mass"]["mass_kg"] == 4.0
    assert metadata["trajectory"]["name"] == "hover"
    assert metadata["parameters"]["VX_TRAJ"] == "2"

    flight = catalog.get(flight_id)
    assert flight is not None and flight.status == "complete" and flight.trajectory == "hover"
    assert flight.size_bytes == path.stat().st_size and 1.0 < flight.duration_s < 6.0
    assert flight.pos_err_max_m == pytest.approx(0.1, abs=1e-3)  # the peer's setpoint is 0.1 m off


async def test_recorder_manual_start_stop_while_disarmed(rig: Any, catalog: Any) -> None:
    _link, recorder, _ = rig
    flight_id = await recorder.start_manual()
    assert recorder.active and recorder.flight_id == flight_id
    assert (await recorder.start_manual()) == flight_id  # no second file
    await asyncio.sleep(0.5)
    assert await recorder.stop_manual() == flight_id
    assert not recorder.active and await recorder.stop_manual() is None
    recorder.wait_idle()
    _, messages, metadata = _read(recorder.path_of(flight_id))
    assert metadata["flight"]["start_reason"] == "manual"
    assert any(c.topic == "/mavlink/raw" for _, c, _ in messages)
    assert catalog.get(flight_id).status == "complete"


def _link_events(messages: list[tuple[Any, Any, Any]]) -> list[dict[str, Any]]:
    return [json.loads(m.data) for _, c, m in messages if c.topic == "/gcs/link"]


async def test_recorder_link_gap_during_armed_flight_continues_the_same_file(
    rig: Any, fake_vehicle: Any, catalog: Any
) -> None:
    """One arm-to-disarm, one file: the link lost and back in between is written to
    /gcs/link, the report lists the gap and integrates no energy across it."""
    link, recorder, _ = rig
    flights_before = len(catalog.list())
    assert (await link.arm()).accepted
    await wait_for_async(lambda: recorder.active, 5.0, "a recording started")
    flight_id = recorder.flight_id
    await asyncio.sleep(0.5)
    fake_vehicle.pause()
    await wait_for_async(lambda: link.link_state == "lost", 5.0, "the link lost")
    assert recorder.active and recorder.flight_id == flight_id
    fake_vehicle.resume()
    await wait_for_async(lambda: link.link_state == "connected", 5.0, "the link back")
    await asyncio.sleep(0.5)
    assert recorder.active and recorder.flight_id == flight_id  # the same recording
    assert (await link.disarm()).accepted
    await wait_for_async(lambda: not recorder.active, 5.0, "the recording closed on disarm")
    recorder.wait_idle()
    assert len(catalog.list()) == flights_before + 1
    path = recorder.path_of(flight_id)
    summary, messages, metadata = _read(path)
    events = _link_events(messages)
    assert [e["event"] for e in events] == ["lost", "back"]
    lost, back = events
    assert lost["state"] == "lost" and lost["silent_s"] >= link.lost_after_s
    assert back["state"] == "connected" and back["gap_s"] >= link.lost_after_s
    assert metadata["flight_end"]["reason"] == "disarm"
    schema = next(
        summary.schemas[c.schema_id] for c in summary.channels.values() if c.topic == "/gcs/link"
    )
    assert schema.name == "voliro.Link"
    for event in events:
        jsonschema.validate(event, json.loads(schema.data))

    report = compute_report(path, MODEL)
    assert report.end_reason == "disarm"
    assert len(report.link_gaps) == 1
    gap = report.link_gaps[0]
    assert gap.duration_s == pytest.approx(back["gap_s"], abs=0.05) and not gap.until_end
    # Energy: battery V * I (the peer's 24 V, 20 A) over the samples, the gap left out.
    t_bat = sorted(m.log_time * 1e-9 for _, c, m in messages if c.topic == "/vehicle/battery")
    covered = t_bat[-1] - t_bat[0] - max(b - a for a, b in itertools.pairwise(t_bat))
    assert report.metrics.energy_j == pytest.approx(24.0 * 20.0 * covered, rel=1e-3)


async def test_recorder_link_lost_beyond_end_after_lost_ends_the_flight(
    gcs_port: int, fake_vehicle: Any, catalog: Any, tmp_path: Path
) -> None:
    link = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    recorder = FlightRecorder(tmp_path / "flights", catalog, MODEL, end_after_lost_s=1.0)
    recorder.attach(link)
    await link.start()
    try:
        await link.wait_connected(5.0)
        assert (await link.arm()).accepted
        await wait_for_async(lambda: recorder.active, 5.0, "a recording started")
        flight_id = recorder.flight_id
        await asyncio.sleep(0.5)
        fake_vehicle.pause()
        await wait_for_async(lambda: link.link_state == "lost", 5.0, "the link lost")
        await wait_for_async(lambda: not recorder.active, 10.0, "the recording ended")
        recorder.wait_idle()
        summary, messages, metadata = _read(recorder.path_of(flight_id))  # finished, indexed
        assert summary.statistics.message_count > 0
        assert metadata["flight_end"]["reason"] == "link lost"
        assert [e["event"] for e in _link_events(messages)] == ["lost"]
        assert catalog.get(flight_id).status == "complete"
        report = compute_report(recorder.path_of(flight_id), MODEL)
        assert report.end_reason == "link lost"
        assert len(report.link_gaps) == 1 and report.link_gaps[0].until_end
        fake_vehicle.resume()  # still armed: the returning link starts a new recording
        await wait_for_async(
            lambda: recorder.active and recorder.flight_id != flight_id, 5.0, "a new recording"
        )
    finally:
        await link.stop()
        recorder.close()


async def test_recorder_heartbeat_of_another_component_does_not_end_the_flight(
    rig: Any, catalog: Any
) -> None:
    """Armed as the autopilot says it: a companion computer's HEARTBEAT (same system,
    component 191, disarmed) neither ends nor splits the recording."""
    import socket

    from voliro_gcs.link.dialect import DIALECT

    link, recorder, _ = rig
    assert (await link.arm()).accepted
    await wait_for_async(lambda: recorder.active, 5.0, "a recording started")
    flight_id = recorder.flight_id
    companion = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    class _Out:
        def write(self, buf: bytes) -> None:
            companion.sendto(buf, ("127.0.0.1", int(link.url.rsplit(":", 1)[1])))

    mav = make_mav(_Out(), 1, 191)
    try:
        for _ in range(5):
            mav.send(DIALECT.MAVLink_heartbeat_message(18, 8, 0, 0, 4, 3))  # ONBOARD_CONTROLLER
            await asyncio.sleep(0.1)
        await asyncio.sleep(0.5)  # the autopilot's next HEARTBEATs (5 Hz) arrive too
        assert recorder.active and recorder.flight_id == flight_id
    finally:
        companion.close()


def test_recorder_path_of_rejects_malformed_ids(tmp_path: Path, catalog: Any) -> None:
    rec = FlightRecorder(tmp_path, catalog, MODEL)
    with pytest.raises(ValueError, match="not a flight id"):
        rec.path_of("../../etc/passwd")


def test_recorder_schemas_are_valid_json_schemas() -> None:
    for name, schema in schemas.TOPIC_SCHEMAS.values():
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["title"] == name


def test_recorder_numbers_roundtrip_float32_and_write_null_for_missing() -> None:
    """Typed topics use 9 significant digits: every float32 MAVLink value reads back
    bit-exact, and what is not a finite number becomes JSON null (never NaN/None text)."""
    import math
    import random

    import numpy as np
    from voliro_gcs.recorder.topics import _nums, _xyz_json, _xyzw_json

    rng = random.Random(7)
    values = [float(np.float32(rng.uniform(-1e4, 1e4) * 10 ** rng.randint(-8, 2)))
              for _ in range(2000)]  # fmt: skip
    for k in range(0, len(values), 12):
        chunk = values[k : k + 12]
        back = json.loads(f"[{_nums(chunk)}]")
        assert [float(np.float32(x)) for x in back] == chunk
    assert json.loads(f"[{_nums([1.5, None, math.nan, -math.inf, 0.0])}]") == [
        1.5, None, None, None, 0.0,
    ]  # fmt: skip
    assert json.loads(f"[{_nums([0.25] * 40)}]") == [0.25] * 40  # beyond the cached formats
    assert json.loads(_xyz_json((1.0, math.nan, 3.0))) == {"x": 1.0, "y": None, "z": 3.0}
    assert json.loads(_xyzw_json((1.0, 0.0, 0.0, 0.0))) == {"x": 0, "y": 0, "z": 0, "w": 1}


def test_recorder_non_finite_values_never_break_a_schema(catalog: Any, tmp_path: Path) -> None:
    """A vehicle may send NaN (PX4 does for unknown fields). A message the tracker rejects as
    implausible is recorded raw only, the others' typed records skip or null what is not
    finite, and the raw channel keeps every message: every typed record validates."""
    import math

    from voliro_gcs.link.decoder import FrameDecoder
    from voliro_gcs.state import VehicleStateTracker

    nan = math.nan
    enc = make_mav(None, 1, 1)
    tilt = [0.1] * 12
    good_pose = [
        enc.attitude_quaternion_encode(10, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        enc.local_position_ned_encode(10, 1.0, 2.0, -1.5, 0.0, 0.0, 0.0),
    ]
    bad = [
        enc.local_position_ned_encode(20, nan, 2.0, -1.5, 0.0, 0.0, 0.0),
        enc.attitude_quaternion_encode(30, nan, 0.0, 0.0, 0.0, nan, 0.0, 0.0),
        enc.local_position_ned_encode(30, 1.0, 2.0, -1.5, nan, 0.0, 0.0),
        enc.position_target_local_ned_encode(
            40, 1, 0b110111111000, nan, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        enc.debug_float_array_encode(50_000, b"TILT", 1, [nan] + tilt[1:] + [0.0] * 46),
        enc.debug_float_array_encode(50_000, b"WRENCH", 2, [nan] + [0.0] * 57),
        enc.battery_status_encode(0, 0, 0, 2500, [24000] + [65535] * 9, -1, -1, -1, -1),
    ]
    tracker = VehicleStateTracker(MODEL)
    recorder = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    recorder.tracker = tracker
    flight_id = recorder.start()
    decode = FrameDecoder(make_mav(None, 255, 190)).decode
    fed = 0
    for msg in good_pose + bad:
        for m in decode(bytes(msg.pack(enc))):
            tracker.apply(m)
            recorder.on_message(m, time.monotonic_ns())
            fed += 1
    recorder.stop()
    _summary, messages, _meta = _read(catalog.path_of(flight_id))
    topics: Counter[str] = Counter()
    for schema, channel, message in messages:
        topics[channel.topic] += 1
        if channel.topic != "/mavlink/raw":
            record = json.loads(message.data)
            jsonschema.Draft202012Validator(json.loads(schema.data)).validate(record)
    assert topics["/mavlink/raw"] == fed
    assert topics["/vehicle/pose"] == 1  # only the finite one of three
    assert topics["/vehicle/twist"] == 1
    assert topics["/vehicle/wrench"] == 0
    # a NaN tilt cannot be a measurement: the tracker rejects the message, so it is raw only
    assert topics["/vehicle/tilt"] == 0
