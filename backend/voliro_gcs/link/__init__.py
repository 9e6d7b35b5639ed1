"""MAVLink I/O (pymavlink): connection, link state, streams, commands, parameters, setpoints,
onboard logs; ``frames`` is the backend's only NED/FRD <-> ENU/FLU conversion."""

from voliro_gcs.link.link import (
    CommandAck,
    LinkError,
    LinkTimeoutError,
    LogDownload,
    LogEntry,
    MavlinkLink,
    ParamError,
    ParamValue,
    mavutil_device,
)

__all__ = [
    "CommandAck",
    "LinkError",
    "LinkTimeoutError",
    "LogDownload",
    "LogEntry",
    "MavlinkLink",
    "ParamError",
    "ParamValue",
    "mavutil_device",
]
