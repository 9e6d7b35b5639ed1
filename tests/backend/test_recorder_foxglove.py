"""Recorded messages against Foxglove's own schema definitions (@foxglove/schemas, npm).

Foxglove and Lichtblick recognise well-known schemas by name and render messages by their
own definitions, so what matters is that every message on a ``foxglove.*`` channel validates
against the official JSON Schema of that name, not only against the copy we register. The
official schemas come from the frontend's devDependency @foxglove/schemas, read with node; the
copy the recorder registers (``recorder/foxglove_schemas.json``) is generated from it, and the
freshness test regenerates it and compares.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import jsonschema
from mcap.reader import make_reader
from voliro_core.mavlink.frames import enu_to_ned, quat_enu_flu_to_ned_frd
from voliro_core.model import VehicleModel
from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import make_mav
from voliro_gcs.recorder import FlightRecorder, generate_foxglove_schemas, schemas
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()


def official_schemas() -> dict[str, Any]:
    """title -> JSON Schema of every Foxglove schema in the installed package (needs node)."""
    return generate_foxglove_schemas.official_schemas()[1]


def _flight_messages(enc: Any) -> list[Any]:
    """A second of the simulator's telemetry mix, with ground truth and a status text."""
    out: list[Any] = [
        enc.home_position_encode(
            473977418, 85455939, 488000, 0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0
        ),
        enc.statustext_encode(6, b"Takeoff complete, holding"),
        enc.heartbeat_encode(29, 12, 129, (4 << 16) | (3 << 24), 4),
    ]
    for k in range(50):
        t_ms = 1000 + 20 * k
        th = 0.02 * k
        pos = enu_to_ned((math.cos(th), math.sin(th), 1.5))
        q = quat_enu_flu_to_ned_frd((math.cos(th / 2), 0.0, 0.0, math.sin(th / 2)))
        tilt = [0.3 * math.sin(th + i) for i in range(6)]
        out += [
            enc.attitude_quaternion_encode(t_ms, *q, 0.01, 0.02, 0.2),
            enc.local_position_ned_encode(t_ms, *pos, 0.1, 0.2, 0.0),
            enc.position_target_local_ned_encode(t_ms, 1, 3072, *pos, 0, 0, 0, 0, 0, 0, 0, 0),
            enc.attitude_target_encode(t_ms, 64, list(q), 0, 0, 0.2, 0),
            enc.debug_float_array_encode(t_ms * 1000, b"TILT", 1, tilt + tilt + [0.0] * 46),
            enc.hil_state_quaternion_encode(
                t_ms * 1000, list(q), 0.0, 0.0, 0.2, 473977418 + k, 85455939, 489500,
                0, 0, 0, 0, 0, 0, 0, 0,
            ),
        ]
    return out


def test_recorder_foxglove_channels_validate_against_the_official_schemas(
    catalog: Any, tmp_path: Path
) -> None:
    official = official_schemas()
    ours = {name for name, _ in schemas.TOPIC_SCHEMAS.values() if name.startswith("foxglove.")}
    assert ours and ours <= set(official), sorted(ours - set(official))

    enc = make_mav(None, 1, 1)
    tracker = VehicleStateTracker(MODEL)
    recorder = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    recorder.tracker = tracker
    flight_id = recorder.start()
    decode = FrameDecoder(make_mav(None, 255, 190)).decode
    for msg in _flight_messages(enc):
        for m in decode(bytes(msg.pack(enc))):
            tracker.apply(m)
            recorder.on_message(m, time.monotonic_ns())
    recorder.stop()

    checked: dict[str, int] = {}
    with open(catalog.path_of(flight_id), "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is None or not schema.name.startswith("foxglove."):
                continue
            spec = official[schema.name]
            validator = jsonschema.validators.validator_for(spec)(spec)
            errors = list(validator.iter_errors(json.loads(message.data)))
            assert not errors, (channel.topic, errors[0].message)
            checked[channel.topic] = checked.get(channel.topic, 0) + 1
    # Every Foxglove-typed topic of a flight was there to check.
    expected = {"/tf", "/vehicle/pose", "/vehicle/setpoint", "/vehicle/pose_truth", "/vehicle/log"}
    assert expected <= set(checked), checked


def test_foxglove_schemas_json_is_what_the_generator_makes_from_the_package(
    tmp_path: Path,
) -> None:
    fresh = generate_foxglove_schemas.generate(tmp_path)
    committed = generate_foxglove_schemas.HERE / generate_foxglove_schemas.OUTPUT_NAME
    assert fresh.read_text() == committed.read_text(), (
        "recorder/foxglove_schemas.json is stale: "
        "run `uv run python -m voliro_gcs.recorder.generate_foxglove_schemas`"
    )
    official = official_schemas()
    for name, registered in schemas.FOXGLOVE.items():
        assert registered == official[name], name
