"""A ULog read in a bounded window: two passes over the file, nothing of the data kept whole.

pyulog parses the definitions section (``ULog(path, parse_header_only=True)``: formats, info,
initial parameters, start time); this module walks the data section, which pyulog can only
load whole (PX4 dev guide "ULog File Format"; pyulog's core.py for the same layout):

- ``scan`` (pass 1) checks the framing, finds the subscriptions ('A'), which of them have
  data ('D'), info ('I') messages of the data section, the first GPS UTC time and
  corruption as pyulog reports it, and measures the largest *lateness* of the wanted
  topics: how far a sample's timestamp lies behind the newest one written before it (PX4's
  logger writes topics as they are polled, not in strict time order).
- ``read_samples`` (pass 2) yields, in file order, the wanted fields of the chosen
  subscriptions and the logged strings ('L'), each with its timestamp.

Both walk a read-only memory map of the file and hand the pages behind them back to the
kernel as they go, so the file never counts in the process's memory as a whole.

``ReorderBuffer`` puts them in time order holding only the samples within the lateness of the
newest one (the window), so memory does not grow with the log; its ``peak`` counter is what
the tests check.
"""

from __future__ import annotations

import heapq
import mmap
import struct
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

# ULog field types -> (struct code, size); bool and char as pyulog reads them (int8).
_TYPES: dict[str, tuple[str, int]] = {
    "int8_t": ("b", 1), "uint8_t": ("B", 1), "int16_t": ("h", 2), "uint16_t": ("H", 2),
    "int32_t": ("i", 4), "uint32_t": ("I", 4), "int64_t": ("q", 8), "uint64_t": ("Q", 8),
    "float": ("f", 4), "double": ("d", 8), "bool": ("b", 1), "char": ("b", 1),
}  # fmt: skip
HEADER_BYTES = 16
_HEADER = struct.Struct("<HB")  # every message after the file header: size, type
_U16 = struct.Struct("<H")
_U64 = struct.Struct("<Q")
_D, _A, _L, _C, _I = ord("D"), ord("A"), ord("L"), ord("C"), ord("I")
# The message types of ULog version 1 (pyulog's MSG_TYPE_*): any other is unknown.
_KNOWN_TYPES = {ord(c) for c in "FDIMPQARSOLCB"}
MAX_MESSAGE_BYTES = 10000  # pyulog's bound for an unknown message: larger means corruption
# The window's hard bound: samples held at once, whatever the lateness the scan measured.
MAX_BUFFERED_SAMPLES = 200_000


# The file is mapped, not read: pages behind the walk are handed back every RELEASE_BYTES so
# the mapped file does not count in the process's memory as a whole (MADV_DONTNEED).
RELEASE_BYTES = 8 << 20
_PAGE = mmap.PAGESIZE


def _release(data: mmap.mmap, done: int, upto: int) -> int:
    """Drop the mapped pages of [done, upto) (page-aligned down); returns the new ``done``."""
    end = upto - upto % _PAGE
    if end > done:
        data.madvise(mmap.MADV_DONTNEED, done, end - done)
        return end
    return done


class UlogFormatError(ValueError):
    """The data section is damaged; the message says how (no file name: the caller adds it)."""


@dataclass
class Subscription:
    """One 'A' message: a topic instance and its flattened fields (pyulog's layout)."""

    msg_id: int
    name: str
    multi_id: int
    fields: dict[str, tuple[str, int]]  # field name -> (struct code, byte offset)
    size: int  # payload bytes after the msg_id (trailing padding removed, as pyulog)
    has_data: bool = False

    def reader(self, names: list[str]) -> tuple[struct.Struct, list[str]]:
        """A struct reading ``names`` from a 'D' message (msg_id included), and the order
        its values come in (by offset, duplicates once). KeyError for a missing field."""
        ordered = sorted(set(names), key=lambda n: self.fields[n][1])
        fmt, at = "<2x", 2  # after the uint16 msg_id
        for n in ordered:
            code, offset = self.fields[n]
            if offset + 2 > at:
                fmt += f"{offset + 2 - at}x"
            fmt += code
            at = offset + 2 + _TYPES_SIZE[code]
        return struct.Struct(fmt), ordered


_TYPES_SIZE = {code: size for code, size in _TYPES.values()}


def flatten(formats: dict[str, Any], name: str) -> tuple[dict[str, tuple[str, int]], int]:
    """The fields of format ``name`` flattened as pyulog names them (``a[0]``, ``s.x``,
    ``s[1].x``) with their struct codes and offsets, and the payload size without the
    trailing padding fields. KeyError for an undefined nested type."""
    out: list[tuple[str, str, int]] = []
    offset = 0

    def walk(prefix: str, type_name: str) -> None:
        nonlocal offset
        for type_fmt, array_size, field_name in formats[type_name].fields:
            base = prefix + field_name
            if type_fmt in _TYPES:
                code, size = _TYPES[type_fmt]
                names = [f"{base}[{i}]" for i in range(array_size)] if array_size else [base]
                for n in names:
                    out.append((n, code, offset))
                    offset += size
            elif array_size:
                for i in range(array_size):
                    walk(f"{base}[{i}].", type_fmt)
            else:
                walk(base + ".", type_fmt)

    walk("", name)
    while out and out[-1][0].startswith("_padding"):
        out.pop()
    size = out[-1][2] + _TYPES_SIZE[out[-1][1]] if out else 0
    return {n: (code, off) for n, code, off in out}, size


class _Utc:
    """Reads (time_utc_usec, timestamp) of a GPS topic's 'D' message."""

    def __init__(self, sub: Subscription) -> None:
        self._struct, order = sub.reader(["time_utc_usec", "timestamp"])
        self._utc = order.index("time_utc_usec")

    def read(self, data: Any, body: int) -> tuple[int, int]:
        values = self._struct.unpack_from(data, body)
        return values[self._utc], values[1 - self._utc]


def _string(data: bytes) -> str:
    return data.decode("utf-8", errors="replace")


def _info(payload: bytes) -> tuple[str, Any] | None:
    """An 'I' message's (key, value) as pyulog reads it (strings and scalars; None else)."""
    key_len = payload[0]
    type_name, _, key = _string(payload[1 : 1 + key_len]).partition(" ")
    raw = payload[1 + key_len :]
    if type_name.startswith("char["):
        return key, _string(raw)
    if type_name in _TYPES and len(raw) == _TYPES[type_name][1]:
        return key, struct.unpack("<" + _TYPES[type_name][0], raw)[0]
    return None


@dataclass
class Scan:
    """What pass 1 found in the data section."""

    data_offset: int
    subscriptions: dict[int, Subscription] = field(default_factory=dict)
    info: dict[str, Any] = field(default_factory=dict)  # 'I' messages after the definitions
    first_utc: dict[tuple[str, int], tuple[int, int]] = field(default_factory=dict)
    lateness_us: int = 0  # of the wanted topics and the logged strings
    messages: int = 0

    def datasets(self) -> dict[tuple[str, int], Subscription]:
        """(topic, instance) -> its subscription with data (the first, if logged twice)."""
        out: dict[tuple[str, int], Subscription] = {}
        for sub in self.subscriptions.values():
            if sub.has_data:
                out.setdefault((sub.name, sub.multi_id), sub)
        return out


def data_offset(data: Any, size: int) -> int:
    """Where the data section starts: the first 'A', 'L' or 'C' message (pyulog's rule)."""
    offset, unpack = HEADER_BYTES, _HEADER.unpack_from
    while offset <= size - _HEADER.size:
        msg_size, msg_type = unpack(data, offset)
        if msg_type in (_A, _L, _C):
            break
        offset += _HEADER.size + msg_size
    return offset


def _cut_short(offset: int, size: int) -> str:
    return f"it ends inside a message ({size} bytes, the last message needs {offset - size} more)"


def framing_error(path: Path) -> str | None:
    """Why the file does not end on a message boundary (cut short), None when it does: the
    3-byte message headers walked, bodies skipped."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        size, offset, unpack = len(data), HEADER_BYTES, _HEADER.unpack_from
        while offset <= size - _HEADER.size:
            offset += _HEADER.size + unpack(data, offset)[0]
    return None if offset == size else _cut_short(offset, size)


def scan(path: Path, formats: dict[str, Any], wanted: set[str], time_topics: set[str]) -> Scan:
    """Pass 1. UlogFormatError for a log cut inside a message or damaged data (pyulog's
    corruption: data of an unknown subscription or of the wrong size, a bad header)."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        size = len(data)
        result = Scan(data_offset(data, size))
        offset, unpack, u16, u64 = result.data_offset, _HEADER.unpack_from, _U16, _U64
        subs = result.subscriptions
        timed: dict[int, tuple[int, int]] = {}  # msg_id -> timestamp offset, size (wanted)
        gps: dict[int, _Utc] = {}
        newest = late = n = 0
        end = size - _HEADER.size
        released, release_at = 0, RELEASE_BYTES
        while offset <= end:
            msg_size, msg_type = unpack(data, offset)
            body = offset + 3
            offset = body + msg_size
            n += 1
            if offset > size:
                break
            if offset > release_at:
                released = _release(data, released, body)
                release_at = released + RELEASE_BYTES
            if msg_type == _D:
                msg_id = u16.unpack_from(data, body)[0]
                sub = subs.get(msg_id)
                if sub is None:
                    raise UlogFormatError(f"data of no subscription (msg_id {msg_id})")
                sub.has_data = True
                ts = timed.get(msg_id)
                if ts is not None:  # a wanted topic: pyulog checks the size of those
                    if msg_size - 2 != ts[1]:
                        raise UlogFormatError(f"{sub.name} data of the wrong size")
                    t = u64.unpack_from(data, body + 2 + ts[0])[0]
                    if t > newest:
                        newest = t
                    elif newest - t > late:
                        late = newest - t
                    g = gps.get(msg_id)
                    if g is not None:
                        utc, boot = g.read(data, body)
                        if utc > 0:
                            result.first_utc.setdefault((sub.name, sub.multi_id), (utc, boot))
                            del gps[msg_id]
            elif msg_type == _A:
                payload = bytes(data[body:offset])
                multi_id, msg_id = payload[0], u16.unpack_from(payload, 1)[0]
                name = _string(payload[3:])
                fields, sub_size = flatten(formats, name)
                subs[msg_id] = Subscription(msg_id, name, multi_id, fields, sub_size)
                if name in wanted and "timestamp" in fields:
                    timed[msg_id] = (fields["timestamp"][1], sub_size)
                    if name in time_topics and "time_utc_usec" in fields:
                        gps[msg_id] = _Utc(subs[msg_id])
            elif msg_type == _L:
                t = u64.unpack_from(data, body + 1)[0]
                if t > newest:
                    newest = t
                elif newest - t > late:
                    late = newest - t
            elif msg_type == _I:
                item = _info(bytes(data[body:offset]))
                if item is not None:
                    result.info[item[0]] = item[1]
            elif msg_type not in _KNOWN_TYPES and (
                msg_type == 0 or msg_size == 0 or msg_size > MAX_MESSAGE_BYTES
            ):
                raise UlogFormatError(f"a bad message header (type {msg_type})")
        if offset != size:
            raise UlogFormatError(_cut_short(offset, size))
        result.lateness_us, result.messages = late, n
    return result


# A pass-2 item: (timestamp us, file order, kind, values); kind: a msg_id, or -1 for 'L'.
Item = tuple[int, int, int, tuple[Any, ...]]
LOGGED = -1


def read_samples(
    path: Path, start: int, readers: dict[int, tuple[struct.Struct, int]]
) -> Iterator[Item]:
    """Pass 2: the values ``readers[msg_id]`` = (struct, index of the timestamp) unpacks of
    every 'D' message of those subscriptions, and every logged string as (level, message),
    in file order."""
    with open(path, "rb") as f, mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as data:
        offset, unpack, end, u64 = start, _HEADER.unpack_from, len(data) - 3, _U64
        u16 = _U16.unpack_from
        seq = 0
        released, release_at = 0, RELEASE_BYTES
        while offset <= end:
            msg_size, msg_type = unpack(data, offset)
            body = offset + 3
            offset = body + msg_size
            if offset > release_at:
                released = _release(data, released, body)
                release_at = released + RELEASE_BYTES
            if msg_type == _D:
                msg_id = u16(data, body)[0]
                reader = readers.get(msg_id)
                if reader is not None:
                    values = reader[0].unpack_from(data, body)
                    seq += 1
                    yield values[reader[1]], seq, msg_id, values
            elif msg_type == _L:
                seq += 1
                level, t = data[body], u64.unpack_from(data, body + 1)[0]
                yield t, seq, LOGGED, (level, _string(bytes(data[body + 9 : offset])))


class ReorderBuffer:
    """Items back in time order (ties in file order), holding only those that a later item
    could still precede: within ``window_us`` of the newest timestamp, at most ``capacity``.

    Past the capacity the oldest time is released early; an item older than what was already
    released is then dropped and counted in ``late`` (never seen in PX4 logs: their lateness
    is milliseconds)."""

    def __init__(self, window_us: int, capacity: int = MAX_BUFFERED_SAMPLES) -> None:
        self.window_us = window_us
        self.capacity = capacity
        self.peak = 0  # most items held at once
        self.late = 0
        self._heap: list[Item] = []
        self._newest = 0
        self._released = -1

    def push(self, item: Item) -> Iterator[Item]:
        """Add ``item``; yields the items that are now final, in order."""
        if item[0] <= self._released:
            self.late += 1
            return
        heap = self._heap
        heapq.heappush(heap, item)
        if item[0] > self._newest:
            self._newest = item[0]
        while heap and (heap[0][0] < self._newest - self.window_us or len(heap) > self.capacity):
            out = heapq.heappop(heap)
            self._released = out[0]
            yield out
        if len(heap) > self.peak:
            self.peak = len(heap)

    def drain(self) -> Iterator[Item]:
        while self._heap:
            yield heapq.heappop(self._heap)
