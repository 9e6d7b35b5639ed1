"""Topics and JSON Schemas of a flight recording (docs/mcap-layout.md).

Foxglove well-known schemas (``foxglove.FrameTransforms``, ``foxglove.PoseInFrame``,
``foxglove.Log``) in their JSON-Schema form, taken verbatim from the official
``@foxglove/schemas`` package into the generated ``foxglove_schemas.json``
(``generate_foxglove_schemas``); schema encoding ``jsonschema`` and message encoding
``json``, as Foxglove and Lichtblick read them. Our own ``voliro.*`` messages have real JSON
Schemas written here (the tests validate recorded messages against them). The raw MAVLink
channel has no schema (schema id 0) and message encoding ``mavlink``: its data are the bytes of
each MAVLink frame exactly as received.
"""

from __future__ import annotations

import json
from importlib import resources
from typing import Any

SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
RAW_MAVLINK_ENCODING = "mavlink"

TOPIC_RAW = "/mavlink/raw"
TOPIC_TF = "/tf"
TOPIC_POSE = "/vehicle/pose"
TOPIC_POSE_TRUTH = "/vehicle/pose_truth"  # simulation only (HIL_STATE_QUATERNION)
TOPIC_SETPOINT = "/vehicle/setpoint"
TOPIC_TWIST = "/vehicle/twist"
TOPIC_ROTORS = "/vehicle/rotors"
TOPIC_TILT = "/vehicle/tilt"
TOPIC_WRENCH = "/vehicle/wrench"
TOPIC_BATTERY = "/vehicle/battery"
TOPIC_MODE = "/vehicle/mode"
TOPIC_LOG = "/vehicle/log"
TOPIC_EXECUTOR = "/executor/status"
TOPIC_LINK = "/gcs/link"  # the ground station's link to the vehicle: gaps, vehicle restarts

_TIME: dict[str, Any] = {
    "type": "object",
    "title": "time",
    "properties": {
        "sec": {"type": "integer", "minimum": 0},
        "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999},
    },
}


def _foxglove_schemas() -> dict[str, dict[str, Any]]:
    """The official Foxglove JSON Schemas by name (generated, see generate_foxglove_schemas)."""
    text = resources.files("voliro_gcs.recorder").joinpath("foxglove_schemas.json").read_text()
    found: dict[str, dict[str, Any]] = json.loads(text)["schemas"]
    return found


FOXGLOVE = _foxglove_schemas()
FRAME_TRANSFORMS = FOXGLOVE["foxglove.FrameTransforms"]
POSE_IN_FRAME = FOXGLOVE["foxglove.PoseInFrame"]
LOG = FOXGLOVE["foxglove.Log"]


def _array(n: int, description: str, nullable: bool = False) -> dict[str, Any]:
    item: dict[str, Any] = {"type": ["number", "null"]} if nullable else {"type": "number"}
    return {
        "type": "array",
        "items": item,
        "minItems": n,
        "maxItems": n,
        "description": description,
    }


def _nullable_number(description: str) -> dict[str, Any]:
    return {"type": ["number", "null"], "description": description}


def _voliro(title: str, description: str, properties: dict[str, Any]) -> dict[str, Any]:
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": {"timestamp": {**_TIME, "description": "vehicle boot time"}, **properties},
        "required": ["timestamp", *properties],
        "additionalProperties": False,
    }


ROTORS = _voliro(
    "voliro.Rotors",
    "The 12 rotors (index 0..11 = rotor 1..12; 0..5 upper on arms 1..6, 6..11 lower); "
    "null where the vehicle does not report the value",
    {
        "rpm": _array(12, "measured speed, rpm", nullable=True),
        "voltage_v": _array(12, "ESC voltage, V", nullable=True),
        "current_a": _array(12, "ESC current, A", nullable=True),
        "power_w": _array(12, "electrical power V * I, W", nullable=True),
        "output": _array(12, "rotor output, thrust fraction of full 0..1", nullable=True),
    },
)
TILT = _voliro(
    "voliro.Tilt",
    "Tilt angles of arms 1..6 (continuous, rad); null where not reported",
    {
        "cmd_rad": _array(6, "commanded tilt angle, rad", nullable=True),
        "meas_rad": _array(6, "measured tilt angle, rad", nullable=True),
    },
)
WRENCH = _voliro(
    "voliro.Wrench",
    "Body wrench [Fx, Fy, Fz, Mx, My, Mz] in body FLU, N and N m",
    {
        "desired_b": _array(6, "desired wrench from the controller"),
        "achieved_b": _array(6, "wrench the actuators achieve"),
    },
)
BATTERY = _voliro(
    "voliro.Battery",
    "Battery state; null where not reported",
    {
        "voltage_v": _nullable_number("voltage, V"),
        "current_a": _nullable_number("current, A"),
        "remaining": _nullable_number("remaining charge 0..1"),
        "energy_used_j": _nullable_number("energy used since boot, J"),
    },
)
TWIST = _voliro(
    "voliro.Twist",
    "Velocity in world ENU and angular velocity in body FLU",
    {
        "velocity_m_s": _array(3, "linear velocity, world ENU, m/s"),
        "angular_velocity_rad_s": _array(3, "angular velocity, body FLU, rad/s"),
    },
)
MODE = _voliro(
    "voliro.Mode",
    "Flight mode (PX4 names), armed and landed state, from HEARTBEAT and EXTENDED_SYS_STATE",
    {
        "mode": {"type": ["string", "null"]},
        "custom_mode": {"type": ["integer", "null"]},
        "armed": {"type": "boolean"},
        "landed": {"type": ["boolean", "null"]},
    },
)
EXECUTOR = _voliro(
    "voliro.ExecutorStatus",
    "Trajectory executor status (running windows bound the report's tracking metrics)",
    {
        "state": {"enum": ["idle", "running", "done", "aborted", "failed"]},
        "trajectory_id": {"type": ["string", "null"]},
        "progress": {"type": "number", "minimum": 0, "maximum": 1},
    },
)
LINK_EVENTS = ("lost", "back", "vehicle_restarted")
LINK = _voliro(
    "voliro.Link",
    "The ground station's link to the vehicle, one record per change: 'lost' when the vehicle "
    "fell silent for the link's lost threshold, 'back' at its first message after that, "
    "'vehicle_restarted' when its boot clock went back (timestamp: vehicle boot time)",
    {
        "event": {"enum": list(LINK_EVENTS)},
        "state": {"enum": ["connected", "lost"], "description": "link state after the event"},
        "silent_s": {
            "type": "number",
            "minimum": 0,
            "description": "time since the vehicle's last message before this record, s",
        },
        "gap_s": {
            "type": ["number", "null"],
            "minimum": 0,
            "description": "on 'back': the gap from the last message before the loss to the "
            "first after it, s; null otherwise",
        },
    },
)

# topic -> (schema name, JSON Schema); the raw channel is separate (no schema).
TOPIC_SCHEMAS: dict[str, tuple[str, dict[str, Any]]] = {
    TOPIC_TF: ("foxglove.FrameTransforms", FRAME_TRANSFORMS),
    TOPIC_POSE: ("foxglove.PoseInFrame", POSE_IN_FRAME),
    TOPIC_POSE_TRUTH: ("foxglove.PoseInFrame", POSE_IN_FRAME),
    TOPIC_SETPOINT: ("foxglove.PoseInFrame", POSE_IN_FRAME),
    TOPIC_LOG: ("foxglove.Log", LOG),
    TOPIC_TWIST: ("voliro.Twist", TWIST),
    TOPIC_ROTORS: ("voliro.Rotors", ROTORS),
    TOPIC_TILT: ("voliro.Tilt", TILT),
    TOPIC_WRENCH: ("voliro.Wrench", WRENCH),
    TOPIC_BATTERY: ("voliro.Battery", BATTERY),
    TOPIC_MODE: ("voliro.Mode", MODE),
    TOPIC_EXECUTOR: ("voliro.ExecutorStatus", EXECUTOR),
    TOPIC_LINK: ("voliro.Link", LINK),
}
