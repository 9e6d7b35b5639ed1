"""The parameter codec of both ends: the value field of PARAM_VALUE / PARAM_SET, a float that
carries int32 parameters too, and the 16-byte parameter id.

PX4 puts the int32's four bytes in the float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE);
ArduPilot converts the number (a C cast). ``casts`` selects ArduPilot's way.
"""

from __future__ import annotations

import struct

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
# PARAM_VALUE.param_id / PARAM_SET.param_id: char[16], NUL-padded, no NUL when 16 long.
PARAM_ID_LEN = 16


def decode_param_value(raw: float, param_type: int, *, casts: bool = False) -> float | int:
    """The parameter's value from the message's float field."""
    if param_type != MAV_PARAM_TYPE_INT32:
        return float(raw)
    if casts:
        return int(raw)
    return int32_of_bytes(struct.pack("<f", raw))


def encode_param_value(value: float | int, param_type: int, *, casts: bool = False) -> float:
    """The message's float field for ``value`` (an int32 parameter needs an integer)."""
    if param_type != MAV_PARAM_TYPE_INT32:
        return float(value)
    if isinstance(value, float) and not value.is_integer():
        raise ValueError(f"value {value!r} is not an integer")
    if casts:
        return float(int(value))
    encoded: float = struct.unpack("<f", struct.pack("<i", int(value)))[0]
    return encoded


def int32_of_bytes(raw4: bytes) -> int:
    """The int32 whose bytes a bytewise-encoded param_value carries. Decode from the payload's
    bytes where they are at hand: a float round trip loses signalling-NaN bit patterns."""
    value: int = struct.unpack("<i", raw4[:4])[0]
    return value


def decode_param_id(param_id: bytes | str) -> str:
    """The parameter name of a param_id field (NUL-padded char[16], as bytes or str)."""
    if isinstance(param_id, bytes):
        param_id = param_id.decode("ascii", "replace")
    return str(param_id).split("\0", 1)[0][:PARAM_ID_LEN]
