"""A small streaming ULog writer (PX4's onboard log format, file version 1).

Format reference: PX4 docs "ULog File Format". Layout written here:

    header (16 B) | 'B' flag bits | 'F' formats | 'I' info | 'P' parameters    (definitions)
    'A' subscriptions | 'D' data | 'L' logged strings | 'S' sync               (data section)

Every message is ``uint16 msg_size | uint8 msg_type | payload``, little-endian, unpadded
fields (pyulog unpacks them with ``<`` formats). Topics are declared up front with
``add_topic`` and then written sample by sample with ``write``; ``close`` flushes the file.
pyulog's own ``ULog.write_ulog`` only re-writes a file it has parsed, so it cannot stream.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from pathlib import Path
from typing import BinaryIO

_MAGIC = b"ULog\x01\x12\x35"
_FILE_VERSION = 1
_SYNC_MAGIC = bytes([0x2F, 0x73, 0x13, 0x20, 0x25, 0x0C, 0xBB, 0x12])

# ULog field type -> struct code
_TYPES: dict[str, str] = {
    "int8_t": "b",
    "uint8_t": "B",
    "int16_t": "h",
    "uint16_t": "H",
    "int32_t": "i",
    "uint32_t": "I",
    "int64_t": "q",
    "uint64_t": "Q",
    "float": "f",
    "double": "d",
    "bool": "?",
    "char": "c",
}

# Log levels of 'L' messages (ASCII digits, as syslog / PX4): MAV_SEVERITY has the same values.
LOG_LEVEL_INFO = 6


class ULogError(ValueError):
    """A topic or field definition the ULog format cannot express."""


class _Topic:
    def __init__(self, msg_id: int, name: str, fields: Sequence[tuple[str, str]]) -> None:
        self.msg_id = msg_id
        self.name = name
        codes = []
        self.field_names: list[str] = []
        self.field_counts: list[int] = []
        for type_name, field_name in fields:
            base, count = _parse_type(type_name)
            codes.append(f"{count}{_TYPES[base]}" if count > 1 else _TYPES[base])
            self.field_names.append(field_name)
            self.field_counts.append(count)
        self.struct = struct.Struct("<" + "".join(codes))
        self.format_text = name + ":" + "".join(f"{t} {n};" for t, n in fields)


def _parse_type(type_name: str) -> tuple[str, int]:
    if "[" in type_name:
        base, rest = type_name.split("[", 1)
        count = int(rest.rstrip("]"))
    else:
        base, count = type_name, 1
    if base not in _TYPES:
        raise ULogError(f"unknown ULog field type {type_name!r}")
    if count < 1:
        raise ULogError(f"array length must be >= 1 in {type_name!r}")
    return base, count


class ULogWriter:
    """Write one ULog file incrementally.

    Args:
        path: file to create.
        start_timestamp_us: the header timestamp, vehicle boot time in microseconds.
    """

    def __init__(self, path: str | Path, start_timestamp_us: int) -> None:
        self.path = Path(path)
        self._start_us = int(start_timestamp_us)
        self._topics: dict[str, _Topic] = {}
        self._info: list[tuple[str, str | int | float]] = []
        self._params: list[tuple[str, int | float]] = []
        self._file: BinaryIO | None = None
        self._in_data = False

    # ------------------------------------------------------------------ definitions
    def add_topic(self, name: str, fields: Sequence[tuple[str, str]]) -> None:
        """Declare a topic; fields are (ULog type, name), without the leading timestamp."""
        if self._in_data:
            raise ULogError("topics must be declared before the first sample")
        if name in self._topics:
            raise ULogError(f"topic {name!r} declared twice")
        full = [("uint64_t", "timestamp"), *fields]
        self._topics[name] = _Topic(len(self._topics), name, full)

    def add_info(self, key: str, value: str | int | float) -> None:
        """An information message such as sys_name or ver_sw (string, int32 or float)."""
        if self._in_data:
            raise ULogError("info messages must be added before the first sample")
        self._info.append((key, value))

    def add_parameter(self, name: str, value: int | float) -> None:
        """An initial parameter value; int -> int32_t, float -> float (as PX4)."""
        if self._in_data:
            raise ULogError("parameters must be added before the first sample")
        self._params.append((name, value))

    # ------------------------------------------------------------------ data
    def write(
        self, topic: str, timestamp_us: int, values: Sequence[float | int | Sequence[float]]
    ) -> None:
        """One sample of a topic; values in the order the fields were declared."""
        self._begin_data()
        t = self._topics[topic]
        flat: list[float | int] = [int(timestamp_us)]
        for value, count in zip(values, t.field_counts[1:], strict=True):
            if count == 1:
                flat.append(value)  # type: ignore[arg-type]
            else:
                seq = list(value)  # type: ignore[arg-type]
                if len(seq) != count:
                    raise ULogError(f"{topic}: expected {count} values, got {len(seq)}")
                flat.extend(seq)
        payload = struct.pack("<H", t.msg_id) + t.struct.pack(*flat)
        self._emit(b"D", payload)

    def log_message(self, level: int, timestamp_us: int, text: str) -> None:
        """A logged string ('L' message), like PX4's mavlink_log / STATUSTEXT."""
        self._begin_data()
        payload = struct.pack("<BQ", 0x30 + max(0, min(7, level)), int(timestamp_us))
        self._emit(b"L", payload + text.encode("utf-8", "replace")[:1000])

    def sync(self) -> None:
        """A sync marker, so a reader can resynchronise after a corrupted stretch."""
        self._begin_data()
        self._emit(b"S", _SYNC_MAGIC)

    def close(self) -> None:
        """Finish the file (also writes the definitions of a file without any sample)."""
        self._begin_data()
        assert self._file is not None
        self._file.flush()
        self._file.close()

    @property
    def closed(self) -> bool:
        return self._file is not None and self._file.closed

    # ------------------------------------------------------------------ internals
    def _emit(self, msg_type: bytes, payload: bytes) -> None:
        assert self._file is not None
        if len(payload) > 0xFFFF:
            raise ULogError("ULog message larger than 65535 bytes")
        self._file.write(struct.pack("<H", len(payload)) + msg_type + payload)

    def _begin_data(self) -> None:
        if self._in_data:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = open(self.path, "wb")  # noqa: SIM115 - kept open while logging
        self._file.write(_MAGIC + struct.pack("<BQ", _FILE_VERSION, self._start_us))
        # Flag bits: no compat/incompat flags, no appended data.
        self._emit(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
        for topic in self._topics.values():
            self._emit(b"F", topic.format_text.encode("ascii"))
        for key, value in self._info:
            self._emit(b"I", _key_value(key, value))
        for name, pvalue in self._params:
            self._emit(b"P", _key_value(name, pvalue))
        for topic in self._topics.values():
            self._emit(b"A", struct.pack("<BH", 0, topic.msg_id) + topic.name.encode("ascii"))
        self._in_data = True


def _key_value(key: str, value: str | int | float) -> bytes:
    if isinstance(value, str):
        data = value.encode("utf-8")
        type_key = f"char[{len(data)}] {key}"
    elif isinstance(value, bool | int):
        data = struct.pack("<i", int(value))
        type_key = f"int32_t {key}"
    else:
        data = struct.pack("<f", float(value))
        type_key = f"float {key}"
    key_bytes = type_key.encode("ascii")
    if len(key_bytes) > 255:
        raise ULogError(f"info key too long: {key!r}")
    return struct.pack("<B", len(key_bytes)) + key_bytes + data
