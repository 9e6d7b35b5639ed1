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
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, BinaryIO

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

# Fields named so are alignment padding (PX4's generator adds them); written as zero bytes.
PADDING_PREFIX = "_padding"

# Log levels of 'L' messages (ASCII digits, as syslog / PX4): MAV_SEVERITY has the same values.
LOG_LEVEL_INFO = 6
WRITE_BUFFER_BYTES = 64 * 1024


class ULogError(ValueError):
    """A topic or field definition the ULog format cannot express."""


class _Topic:
    """A declared topic: its struct, and for named writes its default sample and the place of
    each field in it. ``char[n]`` packs as one bytes value, ``_padding`` fields as pad bytes,
    except at the end: PX4's logger leaves trailing padding out of the data (its topics'
    ``o_size_no_padding``), and readers such as pyulog take a longer sample as corrupt."""

    def __init__(self, msg_id: int, name: str, fields: Sequence[tuple[str, str]]) -> None:
        self.msg_id = msg_id
        self.name = name
        codes = []
        self.field_names: list[str] = []
        self.field_counts: list[int] = []
        self.defaults: list[Any] = []
        self.slots: dict[str, tuple[int, int]] = {}  # name -> (index in defaults, count)
        last = len(fields)
        while last > 0 and fields[last - 1][1].startswith(PADDING_PREFIX):
            last -= 1
        for i, (type_name, field_name) in enumerate(fields):
            base, count = _parse_type(type_name)
            if field_name.startswith(PADDING_PREFIX):
                if i < last:
                    codes.append(f"{count}x")
                continue
            self.field_names.append(field_name)
            if base == "char":
                codes.append(f"{count}s")
                self.field_counts.append(1)
                self.slots[field_name] = (len(self.defaults), 1)
                self.defaults.append(b"")
                continue
            codes.append(f"{count}{_TYPES[base]}" if count > 1 else _TYPES[base])
            self.field_counts.append(count)
            self.slots[field_name] = (len(self.defaults), count)
            zero: Any = False if base == "bool" else 0
            self.defaults.extend([zero] * count)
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
        self._multi_ids: dict[str, int] = {}
        self._info: list[tuple[str, str | int | float, str | None]] = []
        self._params: list[tuple[str, int | float]] = []
        self._file: BinaryIO | None = None
        self._in_data = False

    # ------------------------------------------------------------------ definitions
    def add_topic(self, name: str, fields: Sequence[tuple[str, str]], multi_id: int = 0) -> None:
        """Declare a topic; fields are (ULog type, name), without the leading timestamp."""
        self.add_format(name, [("uint64_t", "timestamp"), *fields], multi_id)

    def add_format(self, name: str, fields: Sequence[tuple[str, str]], multi_id: int = 0) -> None:
        """Declare a topic by its whole format, ``uint64_t timestamp`` first (as PX4's
        formats, which may carry ``_padding`` fields); ``multi_id`` is its uORB instance."""
        if self._in_data:
            raise ULogError("topics must be declared before the first sample")
        if name in self._topics:
            raise ULogError(f"topic {name!r} declared twice")
        if not fields or tuple(fields[0]) != ("uint64_t", "timestamp"):
            raise ULogError(f"topic {name!r}: the first field must be uint64_t timestamp")
        self._topics[name] = _Topic(len(self._topics), name, fields)
        self._multi_ids[name] = multi_id

    def add_info(self, key: str, value: str | int | float, type_name: str | None = None) -> None:
        """An information message such as sys_name or ver_sw: a string, an int (int32_t
        unless ``type_name`` says another integer type, as PX4's uint32_t ver_sw_release) or
        a float."""
        if self._in_data:
            raise ULogError("info messages must be added before the first sample")
        if type_name is not None and (type_name not in _TYPES or type_name in ("char", "bool")):
            raise ULogError(f"info {key!r}: {type_name!r} is not a ULog number type")
        self._info.append((key, value, type_name))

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

    def write_fields(self, topic: str, timestamp_us: int, values: Mapping[str, Any]) -> None:
        """One sample of a topic by field name; fields not given are zero (false, empty).
        Arrays take a sequence of their length, ``char[n]`` takes bytes."""
        self._begin_data()
        t = self._topics[topic]
        flat = list(t.defaults)
        flat[0] = int(timestamp_us)
        slots = t.slots
        for name, value in values.items():
            slot = slots.get(name)
            if slot is None:
                raise ULogError(f"{topic} has no field {name!r}")
            index, count = slot
            if count == 1:
                flat[index] = value
            elif len(value) == count:
                flat[index : index + count] = value
            else:
                raise ULogError(f"{topic}.{name}: expected {count} values, got {len(value)}")
        self._emit(b"D", struct.pack("<H", t.msg_id) + t.struct.pack(*flat))

    def field_names(self, topic: str) -> list[str]:
        """The declared fields of a topic (padding left out), timestamp first."""
        return list(self._topics[topic].field_names)

    def change_parameter(self, name: str, value: int | float) -> None:
        """A parameter changed while logging: a 'P' message in the data section, as PX4's
        logger writes one on every change (readers list them as changed_parameters, dated by
        the sample before)."""
        self._begin_data()
        self._emit(b"P", _key_value(name, value))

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
        # A 64 KiB buffer (~0.5 s of log): few, large writes from the simulation loop.
        self._file = open(self.path, "wb", buffering=WRITE_BUFFER_BYTES)  # noqa: SIM115
        self._file.write(_MAGIC + struct.pack("<BQ", _FILE_VERSION, self._start_us))
        # Flag bits: no compat/incompat flags, no appended data.
        self._emit(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
        for topic in self._topics.values():
            self._emit(b"F", topic.format_text.encode("ascii"))
        for key, value, type_name in self._info:
            self._emit(b"I", _key_value(key, value, type_name))
        for name, pvalue in self._params:
            self._emit(b"P", _key_value(name, pvalue))
        for topic in self._topics.values():
            multi_id = self._multi_ids[topic.name]
            sub = struct.pack("<BH", multi_id, topic.msg_id) + topic.name.encode("ascii")
            self._emit(b"A", sub)
        self._in_data = True


def _key_value(key: str, value: str | int | float, type_name: str | None = None) -> bytes:
    if type_name is not None:
        data = struct.pack("<" + _TYPES[type_name], value)
        type_key = f"{type_name} {key}"
    elif isinstance(value, str):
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
