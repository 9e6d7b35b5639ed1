"""The report's typed topics (docs/mcap-layout.md) as msgspec structs: the fields it reads.

One topic's messages are decoded in a single call, as one JSON array, into these structs:
msgspec skips the fields a report does not read and builds no dicts, several times faster
than ``json.loads`` per message (benchmarks/bench_report.py). A field missing in an older
recording decodes as None, as a null does; a wrong type is a ``msgspec.ValidationError``.
"""

from __future__ import annotations

from typing import Any

import msgspec

from voliro_gcs.recorder import schemas

Floats = list[float | None] | None


class Stamp(msgspec.Struct):
    sec: int
    nsec: int

    @property
    def s(self) -> float:
        return self.sec + self.nsec * 1e-9


class Vec3(msgspec.Struct):
    x: float
    y: float
    z: float


class Quat(msgspec.Struct):
    x: float
    y: float
    z: float
    w: float


class Pose(msgspec.Struct):
    position: Vec3
    orientation: Quat


class PoseRecord(msgspec.Struct):
    """/vehicle/pose, /vehicle/pose_truth, /vehicle/setpoint (foxglove.PoseInFrame + part times)."""

    pose: Pose
    timestamp: Stamp | None = None
    position_timestamp: Stamp | None = None
    orientation_timestamp: Stamp | None = None


class TwistRecord(msgspec.Struct):
    velocity_m_s: Floats = None
    angular_velocity_rad_s: Floats = None


class TiltRecord(msgspec.Struct):
    cmd_rad: Floats = None
    meas_rad: Floats = None


class RotorsRecord(msgspec.Struct):
    rpm: Floats = None
    power_w: Floats = None
    output: Floats = None


class BatteryRecord(msgspec.Struct):
    voltage_v: float | None = None
    current_a: float | None = None
    remaining: float | None = None
    energy_used_j: float | None = None


class WrenchRecord(msgspec.Struct):
    desired_b: Floats = None


class ModeRecord(msgspec.Struct):
    armed: bool | None = None
    landed: bool | None = None


class ExecutorRecord(msgspec.Struct):
    state: str | None = None


class LinkRecord(msgspec.Struct):
    event: str | None = None
    silent_s: float | None = None
    gap_s: float | None = None


RECORD_TYPES: dict[str, type[msgspec.Struct]] = {
    schemas.TOPIC_POSE: PoseRecord,
    schemas.TOPIC_POSE_TRUTH: PoseRecord,
    schemas.TOPIC_SETPOINT: PoseRecord,
    schemas.TOPIC_TWIST: TwistRecord,
    schemas.TOPIC_TILT: TiltRecord,
    schemas.TOPIC_ROTORS: RotorsRecord,
    schemas.TOPIC_BATTERY: BatteryRecord,
    schemas.TOPIC_WRENCH: WrenchRecord,
    schemas.TOPIC_MODE: ModeRecord,
    schemas.TOPIC_EXECUTOR: ExecutorRecord,
    schemas.TOPIC_LINK: LinkRecord,
}

_DECODERS = {
    topic: msgspec.json.Decoder(list[kind])  # type: ignore[valid-type]
    for topic, kind in RECORD_TYPES.items()
}


def decode(topic: str, payloads: list[bytes]) -> list[Any]:
    """The records of one topic's JSON payloads (raises msgspec.MsgspecError if damaged)."""
    if not payloads:
        return []
    return _DECODERS[topic].decode(b"[" + b",".join(payloads) + b"]")
