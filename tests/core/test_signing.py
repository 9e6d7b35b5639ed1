"""MAVLink 2 signing as both ends set it up (voliro_core.mavlink.signing), on pymavlink's codec."""

from __future__ import annotations

import hashlib
from typing import Any

import pytest
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.signing import (
    MAX_STREAMS,
    SigningKeyError,
    enable_signing,
    parse_signing_key,
    share_signing,
)

KEY = bytes(range(32))
OTHER_KEY = bytes(range(1, 33))


def _mav(system: int = 1, component: int = 1) -> Any:
    mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
    mav.robust_parsing = True
    return mav


def _frame(mav: Any) -> bytes:
    buf: bytes = mav.heartbeat_encode(29, 12, 0, 0, 4).pack(mav)
    mav.seq = (mav.seq + 1) % 256
    return buf


def _types(mav: Any, data: bytes) -> list[str]:
    return [m.get_type() for m in mav.parse_buffer(data) or []]


def test_signing_key_hex_is_the_secret_and_anything_else_a_sha256_passphrase() -> None:
    assert parse_signing_key(KEY.hex()) == KEY
    assert parse_signing_key(KEY.hex().upper()) == KEY
    assert parse_signing_key(" correct horse ") == hashlib.sha256(b"correct horse").digest()
    assert parse_signing_key(KEY.hex()[:-1]) == hashlib.sha256(KEY.hex()[:-1].encode()).digest()
    with pytest.raises(SigningKeyError, match="empty"):
        parse_signing_key("  ")
    with pytest.raises(SigningKeyError, match="32 bytes"):
        enable_signing(_mav(), b"short")


def test_signing_signed_frames_pass_unsigned_and_wrong_key_are_refused_and_counted() -> None:
    rx = _mav(255, 190)
    counters = enable_signing(rx, KEY)
    good, unsigned, wrong = _mav(), _mav(), _mav()
    enable_signing(good, KEY)
    enable_signing(wrong, OTHER_KEY)
    assert _types(rx, _frame(good)) == ["HEARTBEAT"]
    assert _types(rx, _frame(unsigned)) == ["BAD_DATA"]
    assert _types(rx, _frame(wrong)) == ["BAD_DATA"]
    assert (counters.unsigned, counters.bad_signature, counters.refused) == (1, 1, 2)


def test_signing_a_replayed_frame_is_refused_on_every_parser_sharing_the_state() -> None:
    rx, other_rx, tx = _mav(255, 190), _mav(255, 190), _mav()
    counters = enable_signing(rx, KEY)
    share_signing(other_rx, rx)
    enable_signing(tx, KEY)
    frame = _frame(tx)
    assert _types(rx, frame) == ["HEARTBEAT"]
    assert _types(rx, frame) == ["BAD_DATA"]
    assert _types(other_rx, frame) == ["BAD_DATA"]
    assert counters.bad_signature == 2


def test_signing_a_forged_future_timestamp_does_not_lock_out_the_real_sender() -> None:
    """pymavlink stores a stream's timestamp before checking the signature; ours checks first."""
    rx, tx, forger = _mav(255, 190), _mav(), _mav()
    enable_signing(rx, KEY)
    enable_signing(tx, KEY)
    enable_signing(forger, OTHER_KEY)
    forger.signing.timestamp = tx.signing.timestamp + 10**12  # same stream, far ahead
    assert _types(rx, _frame(forger)) == ["BAD_DATA"]
    assert _types(rx, _frame(tx)) == ["HEARTBEAT"]


def test_signing_replay_window_keeps_a_bounded_number_of_streams() -> None:
    rx = _mav(255, 190)
    enable_signing(rx, KEY)
    for system in range(1, MAX_STREAMS * 3):
        tx = _mav(system)
        enable_signing(tx, KEY)
        assert _types(rx, _frame(tx)) == ["HEARTBEAT"]
    assert len(rx.signing.stream_timestamps) == MAX_STREAMS
