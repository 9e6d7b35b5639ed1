"""MAVLink I/O (pymavlink): connection, link state, streams, commands, parameters, setpoints,
onboard logs; ``frames`` is the backend's only NED/FRD <-> ENU/FLU conversion.

The names below load lazily: ``voliro_gcs.state`` imports ``voliro_gcs.link.frames`` and the
link imports the state, so this package must not import ``link.link`` eagerly.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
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


def __getattr__(name: str) -> Any:
    if name in __all__:
        from voliro_gcs.link import link

        return getattr(link, name)
    raise AttributeError(f"module 'voliro_gcs.link' has no attribute {name!r}")
