"""FrameDecoder returns exactly what pymavlink's parser returns (fast path and fallbacks)."""

from __future__ import annotations

import random
from typing import Any

from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import DIALECT, make_mav

mav: Any = DIALECT


def _messages() -> list[Any]:
    return [
        mav.MAVLink_heartbeat_message(29, 12, 129, (4 << 16) | (3 << 24), 4, 3),
        mav.MAVLink_attitude_quaternion_message(10, 0.5, 0.5, 0.5, 0.5, 0.1, -0.2, 0.3),
        mav.MAVLink_local_position_ned_message(
            10, 1.0, -2.0, -1.5, 0.0, 0.0, 0.0
        ),  # trailing zeros
        mav.MAVLink_position_target_local_ned_message(10, 1, 3072, 1, 2, 3, 0, 0, 0, 0, 0, 0, 0, 0),
        mav.MAVLink_attitude_target_message(10, 64, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0),
        mav.MAVLink_debug_float_array_message(5000, b"TILT", 1, [0.25] * 12 + [0.0] * 46),
        mav.MAVLink_esc_status_message(4, 99, [5000, 5001, 5002, 5003], [24.0] * 4, [1.5] * 4),
        mav.MAVLink_esc_info_message(0, 1, 2, 12, 1, 15, [0] * 4, [0] * 4, [32767] * 4),
        mav.MAVLink_battery_status_message(0, 0, 0, 2500, [24000] + [65535] * 9, 1800, 5, 123, 87),
        mav.MAVLink_statustext_message(4, b"Arming denied: not landed"),
        mav.MAVLink_param_value_message(b"MPC_XY_VEL_MAX", 12.0, 9, 100, 3),
        mav.MAVLink_log_data_message(0, 900, 90, list(range(90))),
        mav.MAVLink_actuator_output_status_message(1, 18, [0.3] * 12 + [0.1] * 6 + [0.0] * 14),
        mav.MAVLink_command_ack_message(400, 0, 0, 0, 255, 190),
    ]


def _same(a: Any, b: Any) -> None:
    assert a.get_type() == b.get_type()
    assert a.to_dict() == b.to_dict()
    assert bytes(a.get_msgbuf()) == bytes(b.get_msgbuf())
    assert (a.get_srcSystem(), a.get_srcComponent(), a.get_seq()) == (
        b.get_srcSystem(),
        b.get_srcComponent(),
        b.get_seq(),
    )


def test_decoder_matches_pymavlink_on_every_message_type() -> None:
    enc = make_mav(None, 7, 1)
    frames = [m.pack(enc) for m in _messages()]
    fast = FrameDecoder(make_mav(None, 255, 190))
    ref = make_mav(None, 255, 190)
    for frame in frames:
        got, want = fast.decode(frame), ref.parse_buffer(frame)
        assert len(got) == len(want) == 1
        _same(got[0], want[0])
    assert fast.fallbacks == 0


def test_decoder_several_frames_in_one_datagram() -> None:
    enc = make_mav(None, 1, 1)
    datagram = b"".join(m.pack(enc) for m in _messages())
    got = FrameDecoder(make_mav(None, 255, 190)).decode(datagram)
    want = make_mav(None, 255, 190).parse_buffer(datagram)
    assert len(got) == len(want) == len(_messages())
    for a, b in zip(got, want, strict=True):
        _same(a, b)


def test_decoder_bad_crc_and_garbage_fall_back_to_pymavlink() -> None:
    enc = make_mav(None, 1, 1)
    frame = bytearray(_messages()[1].pack(enc))
    frame[-1] ^= 0xFF  # corrupt the checksum
    fast = FrameDecoder(make_mav(None, 255, 190))
    got = fast.decode(bytes(frame))
    assert fast.fallbacks == 1
    assert all(m.get_type() == "BAD_DATA" for m in got)
    rng = random.Random(3)
    for _ in range(200):
        junk = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 80)))
        fast.decode(junk)  # never raises


def test_decoder_mavlink1_frames_use_pymavlink() -> None:
    enc = make_mav(None, 1, 1)
    frame = _messages()[0].pack(enc, force_mavlink1=True)
    fast = FrameDecoder(make_mav(None, 255, 190))
    got = fast.decode(frame)
    assert fast.fallbacks == 1 and got[0].get_type() == "HEARTBEAT"
