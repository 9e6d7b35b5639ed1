"""voliro_core.mavlink.px4 and .params: PX4's custom-mode encoding, mode names and the
parameter codec, as both ends use them."""

from __future__ import annotations

import math
import struct

import pytest
from voliro_core.mavlink import px4
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    decode_param_id,
    decode_param_value,
    encode_param_value,
    int32_of_bytes,
)


def test_px4_mode_names_round_trip() -> None:
    for name in ("HOLD", "TAKEOFF", "LAND", "MISSION", "OFFBOARD", "POSCTL", "RTL", "MANUAL"):
        main, sub = px4.mode_of_name(name)
        assert px4.mode_name_of_custom_mode(px4.encode_custom_mode(main, sub)) == name


def test_px4_custom_mode_layout_is_px4s_union() -> None:
    # px4_custom_mode.h: main mode in byte 2, sub mode in byte 3 (AUTO.LOITER = 4, 3).
    assert px4.encode_custom_mode(px4.MainMode.AUTO, px4.AutoSubMode.LOITER) == 0x03040000
    assert px4.decode_custom_mode(0x03040000) == (4, 3)
    assert px4.mode_name(4, 3) == "HOLD"


def test_px4_unknown_modes_named_by_number_and_refused_by_name() -> None:
    assert px4.mode_name(42, 0) == "MODE.42"
    assert px4.mode_name(4, 42) == "AUTO.42"
    with pytest.raises(ValueError, match=r"unknown PX4 mode 'warp'; known: .*OFFBOARD"):
        px4.mode_of_name("warp")


@pytest.mark.parametrize("value", [0, 1, -1, 7, 2**31 - 1, -(2**31)])
def test_params_int32_bytewise_round_trip(value: int) -> None:
    wire = encode_param_value(value, MAV_PARAM_TYPE_INT32)
    assert decode_param_value(wire, MAV_PARAM_TYPE_INT32) == value
    assert int32_of_bytes(struct.pack("<i", value)) == value


def test_params_int32_signalling_nan_pattern_decoded_from_bytes() -> None:
    # 0x7FA00001 is a signalling NaN as a float: only the payload's bytes keep it.
    assert int32_of_bytes(struct.pack("<i", 0x7FA00001)) == 0x7FA00001


def test_params_int32_is_bytewise_not_a_cast() -> None:
    # PX4 (PARAM_ENCODE_BYTEWISE): the float field holds the int's bytes, 1 is a denormal.
    wire = encode_param_value(1, MAV_PARAM_TYPE_INT32)
    assert struct.pack("<f", wire) == struct.pack("<i", 1)
    assert encode_param_value(3, MAV_PARAM_TYPE_INT32, casts=True) == 3.0


def test_params_real32_passes_through_and_int32_needs_an_integer() -> None:
    assert decode_param_value(0.25, MAV_PARAM_TYPE_REAL32) == 0.25
    assert math.isnan(float(decode_param_value(math.nan, MAV_PARAM_TYPE_REAL32)))
    with pytest.raises(ValueError, match="not an integer"):
        encode_param_value(1.5, MAV_PARAM_TYPE_INT32)


def test_params_id_decoded_from_nul_padded_field() -> None:
    assert decode_param_id(b"MPC_XY_P\0\0\0\0\0\0\0\0") == "MPC_XY_P"
    assert decode_param_id("SIXTEEN_CHARS_ID") == "SIXTEEN_CHARS_ID"
