"""Parameters: the MAVLink parameter protocol on the transport (list, get, set with the
vehicle's echo), PX4's bytewise int32 encoding through ``voliro_core.mavlink.params``."""

from __future__ import annotations

import math
import struct
import time
from dataclasses import dataclass
from typing import Any

from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    decode_param_value,
    encode_param_value,
)

from voliro_gcs.link.errors import LinkTimeoutError, ParamError, ParamUnknownError
from voliro_gcs.link.transport import MavlinkTransport, mavlink
from voliro_gcs.state.messages import StatusTextAssembler, text_bytes

MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_PARAM_TYPE_REAL32 = 9
# How long a refused value waits for its reason (a STATUSTEXT just after the echo).
LATE_REASON_WAIT_S = 0.2


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float | int
    type: str  # "float" | "int32" (docs/api.md)


class Parameters:
    """The vehicle's parameters over ``transport``; remembers each one's MAVLink type."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self._types: dict[str, int] = {}

    def _casts(self) -> bool:
        # ArduPilot converts int32 values to the float field (a C cast); PX4 copies the bytes
        return self.transport.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA

    def _decode(self, m: Any) -> ParamValue:
        ptype = int(m.param_type)
        self._types[m.param_id] = ptype
        value = decode_param_value(m.param_value, ptype, casts=self._casts())
        return ParamValue(m.param_id, value, "int32" if ptype == MAV_PARAM_TYPE_INT32 else "float")

    def _encode(self, value: float | int, ptype: int) -> float:
        try:
            return encode_param_value(value, ptype, casts=self._casts())
        except ValueError as exc:
            raise ParamError(str(exc)) from None

    async def get(self, name: str, *, timeout_s: float = 1.0, retries: int = 3) -> ParamValue:
        """PARAM_REQUEST_READ by name; ParamUnknownError if the vehicle does not know it."""
        tr = self.transport
        sysid, compid = tr.target()
        _check_name(name)
        with tr.subscription(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name) as sub:
            for _ in range(retries + 1):
                tr.send(
                    mavlink.MAVLink_param_request_read_message(sysid, compid, name.encode(), -1)
                )
                m = await tr.next_message(sub, time.monotonic() + timeout_s)
                if m is not None:
                    return self._decode(m)
        raise ParamUnknownError(
            f"parameter {name} unknown to the vehicle (no answer after {retries + 1} requests)"
        )

    async def set(
        self, name: str, value: float | int, *, timeout_s: float = 1.0, retries: int = 3
    ) -> ParamValue:
        """PARAM_SET and wait for the PARAM_VALUE echo; ParamError if the vehicle kept another
        value (with its STATUSTEXT reason)."""
        tr = self.transport
        sysid, compid = tr.target()
        if isinstance(value, float) and not math.isfinite(value):
            raise ParamError(f"value {value!r} for {name} is not finite")
        ptype = self._types.get(name)
        if ptype is None:
            ptype = (
                MAV_PARAM_TYPE_INT32
                if (await self.get(name)).type == "int32"
                else MAV_PARAM_TYPE_REAL32
            )
        encoded = self._encode(value, ptype)
        texts = _StatusTexts()
        with tr.subscription(
            lambda m: (
                (m.get_type() == "PARAM_VALUE" and m.param_id == name)
                or m.get_type() == "STATUSTEXT"
            )
        ) as sub:
            for _ in range(retries + 1):
                tr.send(
                    mavlink.MAVLink_param_set_message(sysid, compid, name.encode(), encoded, ptype)
                )
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    if m.get_type() == "STATUSTEXT":
                        texts.add(m)
                        continue
                    got = self._decode(m)
                    if _same_value(got.value, value, got.type):
                        return got
                    # The reason may follow the echo, possibly in several chunks.
                    late_deadline = time.monotonic() + LATE_REASON_WAIT_S
                    while not texts.about(name) or texts.pending():
                        late = await tr.next_message(sub, late_deadline)
                        if late is None:
                            break
                        if late.get_type() == "STATUSTEXT":
                            texts.add(late)
                    texts.flush()
                    # The vehicle's own words, once and as sent; else what it kept.
                    reason = texts.about(name) or (
                        f"the vehicle kept {name} = {got.value!r} (asked for {value!r})"
                    )
                    raise ParamError(reason)
        raise LinkTimeoutError(f"no PARAM_VALUE echo for {name} after {retries + 1} attempts")

    async def get_all(self, *, timeout_s: float = 2.0, retries: int = 3) -> list[ParamValue]:
        """All parameters (PARAM_REQUEST_LIST, then missing indices one by one)."""
        tr = self.transport
        sysid, compid = tr.target()
        by_index: dict[int, ParamValue] = {}
        count: int | None = None
        with tr.subscription(lambda m: m.get_type() == "PARAM_VALUE") as sub:
            tr.send(mavlink.MAVLink_param_request_list_message(sysid, compid))
            for attempt in range(retries + 1):
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    count = int(m.param_count)
                    if 0 <= m.param_index < count:
                        by_index[int(m.param_index)] = self._decode(m)
                    if len(by_index) >= count:
                        return [by_index[i] for i in sorted(by_index)]
                    deadline = time.monotonic() + min(timeout_s, 0.5)
                if count is None:
                    if attempt < retries:
                        tr.send(mavlink.MAVLink_param_request_list_message(sysid, compid))
                    continue
                for i in range(count):
                    if i not in by_index:
                        tr.send(mavlink.MAVLink_param_request_read_message(sysid, compid, b"", i))
        got = len(by_index)
        raise LinkTimeoutError(
            f"parameter list incomplete: {got} of {count if count is not None else '?'}"
        )


class _StatusTexts:
    """The STATUSTEXTs received while a PARAM_SET waits, reassembled by the console's
    assembler (one implementation of the chunk rules), kept as whole texts."""

    def __init__(self) -> None:
        self._assembler = StatusTextAssembler()
        self._done: list[str] = []

    def add(self, m: Any) -> None:
        component = int(m.get_srcComponent()) if hasattr(m, "get_srcComponent") else 0
        text_id, chunk_seq = int(getattr(m, "id", 0) or 0), int(getattr(m, "chunk_seq", 0) or 0)
        done = self._assembler.feed(
            component, int(m.severity), text_bytes(m), text_id, chunk_seq, time.monotonic()
        )
        self._done += [a.text for a in done]

    def flush(self) -> None:
        """Keep incomplete chunked texts too (a last chunk of exactly 50 bytes has no end)."""
        self._done += [a.text for a in self._assembler.end_all()]

    def pending(self) -> bool:
        return self._assembler.pending

    def about(self, name: str) -> str:
        """The texts that name the parameter, joined by a space (usually one)."""
        return " ".join(t for t in self._done if name in t)


def _check_name(name: str) -> None:
    if not name or len(name) > 16 or not name.isascii():
        raise ParamError(f"parameter name {name!r} must be 1..16 ASCII characters")


def _same_value(got: float | int, wanted: float | int, ptype: str) -> bool:
    if ptype == "int32":
        return int(got) == int(wanted)
    # PARAM_VALUE carries float32: compare at float32 precision.
    as_f32: float = struct.unpack("<f", struct.pack("<f", float(wanted)))[0]
    return math.isclose(float(got), as_f32, rel_tol=1e-6, abs_tol=1e-9)
