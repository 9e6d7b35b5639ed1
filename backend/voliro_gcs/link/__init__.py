"""MAVLink I/O: our own ports (UDP, TCP, serial), a transport (framing with pymavlink's codec,
the pinned vehicle and the other components, link state, heartbeat, signing) and one
module per capability on it (commands, parameters, setpoints, onboard logs, component
metadata over FTP), composed by ``MavlinkLink``. Frames (NED/FRD <-> ENU/FLU) come from
``voliro_core.mavlink.frames``."""

from voliro_gcs.link.commands import CommandAck, Commands
from voliro_gcs.link.component_metadata import ComponentMetadataClient, ParameterMetadataFile
from voliro_gcs.link.components import Component
from voliro_gcs.link.errors import (
    CommandTimeoutError,
    FtpError,
    LinkError,
    LinkTimeoutError,
    LogNotFoundError,
    MetadataError,
    ParamError,
    ParamUnknownError,
)
from voliro_gcs.link.link import MavlinkLink
from voliro_gcs.link.logs import LogDownload, LogEntry, Logs
from voliro_gcs.link.parameters import Parameters, ParamValue
from voliro_gcs.link.setpoints import Setpoints
from voliro_gcs.link.sockets import LinkUrl, forward_address, mavutil_device, parse_link_url
from voliro_gcs.link.transport import MavlinkTransport

__all__ = [
    "CommandAck",
    "CommandTimeoutError",
    "Commands",
    "Component",
    "ComponentMetadataClient",
    "FtpError",
    "LinkError",
    "LinkTimeoutError",
    "LinkUrl",
    "LogDownload",
    "LogEntry",
    "LogNotFoundError",
    "Logs",
    "MavlinkLink",
    "MavlinkTransport",
    "MetadataError",
    "ParamError",
    "ParamUnknownError",
    "ParamValue",
    "ParameterMetadataFile",
    "Parameters",
    "Setpoints",
    "forward_address",
    "mavutil_device",
    "parse_link_url",
]
