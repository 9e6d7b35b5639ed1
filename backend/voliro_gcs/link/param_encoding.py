"""The value field of PARAM_VALUE / PARAM_SET: a float that carries int32 parameters too.

PX4 puts the int32's four bytes in the float (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE);
ArduPilot converts the number (a C cast). ``casts`` selects ArduPilot's way.
"""

from __future__ import annotations

import struct

MAV_PARAM_TYPE_INT32 = 6


def decode_param_value(raw: float, param_type: int, *, casts: bool = False) -> float | int:
    """The parameter's value from the message's float field."""
    if param_type != MAV_PARAM_TYPE_INT32:
        return float(raw)
    if casts:
        return int(raw)
    value: int = struct.unpack("<i", struct.pack("<f", raw))[0]
    return value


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
