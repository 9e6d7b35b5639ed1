"""The endpoint's parameter protocol, as PX4's ``mavlink_parameters``: PARAM_REQUEST_LIST,
PARAM_REQUEST_READ and PARAM_SET over the flight software's ``ParameterStore``.

int32 parameters travel bytewise in the float field (MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_
BYTEWISE, the codec is core's ``voliro_core.mavlink.params``). A list request is answered in
bursts of ``PARAM_BURST`` messages per link and poll, so that a full list does not flood the
socket in one tick. Details: docs/mavlink.md.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    decode_param_id,
    encode_param_value,
    int32_of_bytes,
)

from voliro_sim.flight import ParameterStore
from voliro_sim.mavlink.link import Address, Handler, StatusSink, UdpLink, addressed_to_us

# PARAM_VALUE messages sent per link and poll while answering PARAM_REQUEST_LIST.
PARAM_BURST = 20


class ParameterService:
    """PARAM_* messages of both links; ``poll(link)`` sends the due part of a list answer."""

    def __init__(
        self, params: ParameterStore, links: Sequence[UdpLink], status: StatusSink
    ) -> None:
        self._params = params
        self._links = tuple(links)
        self._status = status  # endpoint refusals (to every link and the onboard log)
        self._names: list[str] = list(params.names())
        self._index = {n: i for i, n in enumerate(self._names)}
        # Per link: (parameter index, requester) still to send for a PARAM_REQUEST_LIST.
        self._pending: dict[str, deque[tuple[int, Address]]] = {ln.name: deque() for ln in links}

    def handlers(self) -> dict[str, Handler]:
        return {
            "PARAM_REQUEST_LIST": self._on_request_list,
            "PARAM_REQUEST_READ": self._on_request_read,
            "PARAM_SET": self._on_set,
        }

    def values(self) -> dict[str, int | float]:
        """Every parameter's current value (the onboard log's initial parameters)."""
        return {n: self._params.get(n) for n in self._names}

    def poll(self, link: UdpLink) -> None:
        pending = self._pending[link.name]
        for _ in range(min(PARAM_BURST, len(pending))):
            index, addr = pending.popleft()
            link.send(self._value_msg(link.mav, self._names[index]), to=addr)

    def _value_msg(self, mav: Any, name: str) -> Any:
        value = self._params.get(name)
        if self._params.type_of(name) == "int32":
            wire = encode_param_value(int(value), MAV_PARAM_TYPE_INT32)
            ptype = MAV_PARAM_TYPE_INT32
        else:
            wire, ptype = float(value), MAV_PARAM_TYPE_REAL32
        return mav.param_value_encode(
            name.encode("ascii"), wire, ptype, len(self._names), self._index[name]
        )

    def _on_request_list(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        self._pending[link.name].extend((i, addr) for i in range(len(self._names)))

    def _on_request_read(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        if msg.param_index >= 0:
            if msg.param_index >= len(self._names):
                return  # PX4 stays silent on unknown parameters
            name = self._names[msg.param_index]
        else:
            name = decode_param_id(msg.param_id)
            if name not in self._index:
                return
        link.send(self._value_msg(link.mav, name), to=addr)

    def _on_set(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        name = decode_param_id(msg.param_id)
        if name not in self._index:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"param set: unknown parameter {name!r}")
            return
        int_param = self._params.type_of(name) == "int32"
        if msg.param_type != (MAV_PARAM_TYPE_INT32 if int_param else MAV_PARAM_TYPE_REAL32):
            # PX4 (mavlink_parameters.cpp) sets nothing and sends no PARAM_VALUE when the
            # message's type is not the parameter's: INT32 for int32, REAL32 for float.
            self._status(
                mavlink.MAV_SEVERITY_WARNING, f"[pm] param types mismatch param: {name}"
            )
            return
        # An int32's bytes from the payload as sent (see _raw_payload).
        value: float | int = (
            int32_of_bytes(_raw_payload(msg)[0:4]) if int_param else float(msg.param_value)
        )
        reason = self._params.set(name, value)
        if reason is not None:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"param {name} refused: {reason}")
        # Echo the (new or unchanged) value on every link, as PX4 does.
        for other in self._links:
            other.send(self._value_msg(other.mav, name))


def _raw_payload(msg: Any) -> bytes:
    """The message's payload bytes as received, zero-padded back to full length (MAVLink 2
    truncates trailing zeros). Floats decoded by pymavlink lose signalling-NaN bit patterns,
    which bytewise-encoded int32 parameters can be."""
    buf = bytes(msg.get_msgbuf())
    header_len = 10 if buf[0] == 0xFD else 6
    payload = buf[header_len : header_len + buf[1]]
    full_len: int = msg.unpacker.size
    return payload.ljust(full_len, b"\0")
