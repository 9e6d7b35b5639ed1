"""The link's errors, one family per capability; the API maps each to a status code
(``voliro_gcs.api.errors``)."""

from __future__ import annotations


class LinkError(RuntimeError):
    """The link is not running, the vehicle is unknown or did not answer."""


class LinkTimeoutError(LinkError):
    """No answer from the vehicle within the timeout, after all retries."""


class CommandTimeoutError(LinkTimeoutError):
    """No COMMAND_ACK for a COMMAND_LONG, after all retries."""


class ParamError(LinkError):
    """The vehicle refused a parameter's new value, or the name or value is not valid."""


class ParamUnknownError(ParamError):
    """The vehicle does not know the parameter (no PARAM_VALUE for its name)."""


class LogNotFoundError(LinkError):
    """The vehicle has no onboard log of that id."""


class FtpError(LinkError):
    """The vehicle answered a MAVLink FTP request with a NAK, or sent an inconsistent file."""


class MetadataError(LinkError):
    """The vehicle's component metadata is missing, unreadable or not in PX4's schema."""
