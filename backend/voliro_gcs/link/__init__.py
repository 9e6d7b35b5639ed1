"""MAVLink I/O (pymavlink): a transport (connection, framing, link state, heartbeat) and one
module per capability on it (commands, parameters, setpoints, onboard logs), composed by
``MavlinkLink``. Frames (NED/FRD <-> ENU/FLU) come from ``voliro_core.mavlink.frames``."""

from voliro_gcs.link.commands import CommandAck, Commands
from voliro_gcs.link.errors import (
    CommandTimeoutError,
    LinkError,
    LinkTimeoutError,
    LogNotFoundError,
    ParamError,
    ParamUnknownError,
)
from voliro_gcs.link.link import MavlinkLink
from voliro_gcs.link.logs import LogDownload, LogEntry, Logs
from voliro_gcs.link.parameters import Parameters, ParamValue
from voliro_gcs.link.setpoints import Setpoints
from voliro_gcs.link.transport import MavlinkTransport, mavutil_device

__all__ = [
    "CommandAck",
    "CommandTimeoutError",
    "Commands",
    "LinkError",
    "LinkTimeoutError",
    "LogDownload",
    "LogEntry",
    "LogNotFoundError",
    "Logs",
    "MavlinkLink",
    "MavlinkTransport",
    "ParamError",
    "ParamUnknownError",
    "ParamValue",
    "Parameters",
    "Setpoints",
    "mavutil_device",
]
