"""FrameDecoder: the receive path's MAVLink 2 decoder, producing pymavlink's message objects.

pymavlink's ``parse_buffer`` feeds bytes one frame at a time through a general state machine
(MAVLink 1 and 2, resynchronisation, signing, statistics). A UDP datagram from PX4 or
voliro-sim holds whole, unsigned MAVLink 2 frames, so the common case can be decoded directly:
check the header and the CRC (CRC_EXTRA of the dialect, the same C CRC routine pymavlink
uses), unpack the payload with the message class's own ``struct`` layout and field order,
build the same message object pymavlink builds (``_msgbuf`` = the frame's bytes as received,
``_header``, ``_crc``). Anything else (MAVLink 1, signed frames, unknown ids, a bad CRC,
partial frames: serial and TCP streams) goes to pymavlink's parser unchanged, so the result
is what pymavlink returns, only faster. The tests compare the two on every message type.
With MAVLink signing set up on ``mav`` everything goes to pymavlink's parser, which checks
the signatures.
"""

from __future__ import annotations

import operator
import struct
from typing import Any

from voliro_gcs.link.dialect import DIALECT

_mod: Any = DIALECT
MAGIC_V2 = 0xFD
HEADER_V2_BYTES = 10
CHECKSUM_BYTES = 2
_CRC = struct.Struct("<H")


class _Plan:
    """How to turn one message id's payload into constructor arguments."""

    __slots__ = ("char_args", "cls", "crc_extra", "getter", "size", "slices", "unpack")

    def __init__(self, cls: Any) -> None:
        self.cls = cls
        self.crc_extra = bytes([cls.crc_extra])
        self.size = cls.unpacker.size
        self.unpack = cls.unpacker.unpack
        # fieldnames order -> (start, stop) into the unpacked tuple (stop None: scalar)
        lengths = cls.lengths
        starts = [sum(lengths[:k]) for k in range(len(lengths))]
        slices: list[tuple[int, int | None]] = []
        for order in cls.orders:
            length = lengths[order]
            start = starts[order]
            is_array = (
                length > 1
                and cls.fieldtypes[cls.fieldnames.index(cls.ordered_fieldnames[order])] != "char"
            )
            slices.append((start, start + length) if is_array else (start, None))
        self.slices = tuple(slices)
        # Without arrays one itemgetter reorders the whole tuple (the common case).
        self.getter = (
            operator.itemgetter(*[a for a, _ in slices])
            if all(stop is None for _, stop in slices) and len(slices) > 1
            else None
        )
        self.char_args = tuple(k for k, ftype in enumerate(cls.fieldtypes) if ftype == "char")


class FrameDecoder:
    """``decode(datagram) -> list of messages``; ``mav`` is the pymavlink fallback parser."""

    def __init__(self, mav: Any) -> None:
        self.mav = mav
        self._plans: dict[int, _Plan | None] = {}
        crc = getattr(_mod, "mcrf4xx", None)
        self._crc16 = crc  # fastcrc's C routine, or None: then everything falls back
        self.fallbacks = 0

    def _plan(self, msg_id: int) -> _Plan | None:
        plan = self._plans.get(msg_id, False)
        if plan is False:
            cls = _mod.mavlink_map.get(msg_id)
            plan = _Plan(cls) if cls is not None else None
            self._plans[msg_id] = plan
        return plan  # type: ignore[return-value]

    def decode(self, data: bytes) -> list[Any]:
        crc16 = self._crc16
        n = len(data)
        # With signing on, every frame must pass pymavlink's signature check: no fast path
        # (it would take unsigned frames as they are).
        if crc16 is None or self.mav.signing.secret_key is not None:
            return self._fallback(data)
        if n < HEADER_V2_BYTES + CHECKSUM_BYTES or data[0] != MAGIC_V2:
            return self._fallback(data)
        out: list[Any] = []
        view = memoryview(data)
        i = 0
        while i < n:
            if n - i < HEADER_V2_BYTES + CHECKSUM_BYTES or data[i] != MAGIC_V2 or data[i + 2] != 0:
                return out + self._fallback(data[i:])  # signed / incompatible / torn
            mlen = data[i + 1]
            end = i + HEADER_V2_BYTES + mlen + CHECKSUM_BYTES
            if end > n:
                return out + self._fallback(data[i:])
            msg_id = data[i + 7] | (data[i + 8] << 8) | (data[i + 9] << 16)
            plan = self._plan(msg_id)
            if plan is None:
                return out + self._fallback(data[i:])
            body_end = end - CHECKSUM_BYTES
            crc = crc16(plan.crc_extra, crc16(view[i + 1 : body_end], 0xFFFF))
            if crc != _CRC.unpack_from(data, body_end)[0]:
                return out + self._fallback(data[i:])
            payload = data[i + HEADER_V2_BYTES : body_end]
            if mlen < plan.size:
                payload = bytes(payload) + bytes(plan.size - mlen)  # MAVLink 2 trims zeros
            elif mlen > plan.size:
                payload = payload[: plan.size]
            t = plan.unpack(payload)
            if plan.getter is not None:
                args: list[Any] | tuple[Any, ...] = plan.getter(t)
            else:
                args = [(t[a] if stop is None else list(t[a:stop])) for a, stop in plan.slices]
            if plan.char_args:
                args = list(args)
                for k in plan.char_args:
                    args[k] = args[k].rstrip(b"\x00")
            msg = plan.cls(*args)
            msg._signed = False
            msg._msgbuf = bytearray(data[i:end])
            msg._payload = msg._msgbuf[HEADER_V2_BYTES : HEADER_V2_BYTES + mlen]
            msg._crc = crc
            header = msg._header  # made by the constructor with msgId set: fill in the rest
            header.compat_flags = data[i + 3]
            header.mlen = mlen
            header.seq = data[i + 4]
            header.srcSystem = data[i + 5]
            header.srcComponent = data[i + 6]
            out.append(msg)
            i = end
        return out

    def _fallback(self, data: bytes) -> list[Any]:
        self.fallbacks += 1
        return list(self.mav.parse_buffer(data) or ())
