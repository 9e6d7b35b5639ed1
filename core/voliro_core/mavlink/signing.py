"""MAVLink 2 message signing, as both ends use it: the key format and a signing setup.

Key (``parse_signing_key``): 64 hexadecimal characters are the 32-byte secret itself;
anything else is a passphrase, and the secret is its SHA-256 digest (UTF-8), as MAVProxy's
``signing setup <passphrase>`` and QGroundControl derive it, so the same passphrase works
there too.

``enable_signing(mav, key)`` sets up one pymavlink ``MAVLink`` object (``share_signing``
gives others the same state): outgoing frames are
signed, incoming frames must carry a valid signature (unsigned and wrongly signed frames
become BAD_DATA and are counted), and the signature is checked before the replay timestamp
is believed. pymavlink's own ``check_signature`` stores a stream's timestamp before it
compares the signature, so one forged frame with a future timestamp would make the real
vehicle's frames "old" from then on, and it keeps a timestamp per (link, system, component)
without bound; this module's check does neither.
"""

from __future__ import annotations

import hashlib
import hmac
import re
import time
from collections import OrderedDict
from types import MethodType
from typing import Any

KEY_BYTES = 32
_HEX_KEY = re.compile(r"[0-9a-fA-F]{64}")
# MAVLink signing timestamps count 10 µs units since 2015-01-01 00:00 UTC.
_EPOCH_2015_S = 1_420_070_400
_TICKS_PER_S = 100_000
# A new stream's first timestamp may lag ours by at most this (the MAVLink spec's one minute).
NEW_STREAM_MAX_LAG_TICKS = 60 * _TICKS_PER_S
# Streams (link id, system, component) whose last timestamp is remembered; the oldest is
# forgotten beyond this, so memory stays bounded whatever a sender invents.
MAX_STREAMS = 64


class SigningKeyError(ValueError):
    """The configured signing key cannot be used."""


def parse_signing_key(text: str) -> bytes:
    """The 32-byte secret of a configured key: 64 hex characters as they are, else the
    SHA-256 of the passphrase. An empty or blank key is an error (leave the option unset)."""
    value = text.strip()
    if not value:
        raise SigningKeyError(
            "signing key is empty: give 64 hex characters or a passphrase, or leave it unset"
        )
    if _HEX_KEY.fullmatch(value):
        return bytes.fromhex(value)
    return hashlib.sha256(value.encode("utf-8")).digest()


def now_timestamp() -> int:
    """The MAVLink signing timestamp of now (10 µs ticks since 2015)."""
    return int((max(time.time(), _EPOCH_2015_S) - _EPOCH_2015_S) * _TICKS_PER_S)


class SigningCounters:
    """Frames refused by the signature check of one MAVLink object (read from pymavlink's
    counts: it asks the unsigned-callback, which refuses, for every frame it did not verify)."""

    def __init__(self, mav: Any) -> None:
        self._signing = mav.signing

    @property
    def bad_signature(self) -> int:
        """Signed frames whose signature does not verify, or whose timestamp is replayed."""
        return int(self._signing.badsig_count)

    @property
    def unsigned(self) -> int:
        """Frames without a signature."""
        return int(self._signing.reject_count - self._signing.badsig_count)

    @property
    def refused(self) -> int:
        return int(self._signing.reject_count)


def enable_signing(mav: Any, key: bytes, *, link_id: int = 0) -> SigningCounters:
    """Sign everything ``mav`` packs and accept only validly signed frames it parses.

    Returns the counters its refusals go to. ``mav`` is a pymavlink ``MAVLink`` of the
    project's dialect; parse with ``robust_parsing`` so a refused frame is BAD_DATA.
    """
    if len(key) != KEY_BYTES:
        raise SigningKeyError(f"signing key must be {KEY_BYTES} bytes, got {len(key)}")
    signing = mav.signing
    signing.secret_key = key
    signing.sign_outgoing = True
    signing.link_id = link_id
    signing.timestamp = now_timestamp()
    signing.stream_timestamps = OrderedDict()
    signing.allow_unsigned_callback = _refuse
    sign_unpack = mav.mav_sign_unpacker.unpack

    def check_signature(self: Any, msgbuf: bytearray, src_system: int, src_component: int) -> bool:
        expected = hashlib.sha256(key + bytes(msgbuf[:-6])).digest()[:6]
        if not hmac.compare_digest(expected, bytes(msgbuf[-6:])):
            return False
        tlow, thigh = sign_unpack(msgbuf[-12:-6])
        timestamp = tlow + (thigh << 32)
        streams: OrderedDict[tuple[int, int, int], int] = self.signing.stream_timestamps
        stream = (msgbuf[-13], src_system, src_component)
        last = streams.get(stream)
        if last is not None:
            if timestamp <= last:
                return False  # replayed or reordered
        elif timestamp + NEW_STREAM_MAX_LAG_TICKS < self.signing.timestamp:
            return False  # a new stream far in the past: a recorded frame played back
        streams[stream] = timestamp
        streams.move_to_end(stream)
        while len(streams) > MAX_STREAMS:
            streams.popitem(last=False)
        self.signing.timestamp = max(self.signing.timestamp, timestamp)
        return True

    mav.check_signature = MethodType(check_signature, mav)
    return SigningCounters(mav)


def share_signing(mav: Any, source: Any) -> None:
    """Give ``mav`` the signing state of ``source`` (set up by ``enable_signing``): the same
    key, counters and replay timestamps, so a replay is refused whichever parser reads it."""
    if source.signing.secret_key is None:
        raise SigningKeyError("share_signing: the source has no signing set up")
    mav.signing = source.signing
    mav.check_signature = MethodType(source.check_signature.__func__, mav)


def _refuse(_mav: Any, _msg_id: int) -> bool:
    """pymavlink's allow-unsigned callback: nothing unverified is accepted."""
    return False
