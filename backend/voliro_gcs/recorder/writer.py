"""FlightWriter: one MCAP file, written crash-safe (zstd chunks finished about every 1 s).

The records are the mcap library's public record types (``mcap.records``: Header, Schema,
Channel, Chunk, ChunkIndex, Metadata, Statistics, Footer, ...), each written with its own
``write(RecordBuilder)``; only the Message records inside a chunk are packed here with one
``struct.pack`` each, in the layout of the MCAP specification. ``mcap.writer.Writer`` is not
used for flight files: its ``add_message`` builds a dataclass and a dozen BytesIO writes per
message (about 14 us against 3 us here), which would make the recorder the slowest part of the
link's receive path (benchmarks/bench_ingest.py). Recovery (``recorder.recovery``) does use it.

Layout: magic, Header, the Schemas and Channels of ``recorder.schemas``, then one zstd Chunk
(with its MessageIndexes) each time ``flush_interval_s`` has passed or the chunk outgrew
``chunk_size_bytes``, Metadata records as they come; ``close`` adds DataEnd, the summary
section (schemas, channels, statistics, chunk and metadata indexes, summary offsets) and the
Footer. Every finished chunk is handed to the OS at once, so a ``kill -9`` loses at most the
chunk in progress, and the file up to there is readable record by record (recovery).

Write errors (ENOSPC, EIO, ...): the file is unbuffered, so an error surfaces at the write that
failed and the bookkeeping only counts records fully written. The writer then stops (no more
writes, ``error`` holds the OSError), cuts the torn record off (``ftruncate`` to the last whole
record), drops the unwritten chunk's messages from the statistics and finishes the file with
its summary and footer, so what was written is a valid MCAP (``finalised``). The room for that
is kept from the start: ``<name>.reserve`` next to the file, allocated (``posix_fallocate``) at
least as large as the summary would be and grown with it, is deleted just before the summary
is written (and at every close). If even that does not fit, the file ends at its last whole
record, which recovery makes valid later. ``on_error(exc)`` is then called once, outside the
writer's lock.
"""

from __future__ import annotations

import contextlib
import json
import os
import struct
import sys
import threading
import time
import zlib
from array import array
from collections.abc import Callable
from pathlib import Path
from typing import Any

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

from voliro_gcs.recorder import schemas

PROFILE = ""  # no ROS profile: JSON + raw MAVLink
LIBRARY = "voliro-gcs recorder"
MAGIC = b"\x89MCAP0\r\n"  # MCAP specification, version 0

# opcode, record length, channel id, sequence, log time, publish time (MCAP Message record)
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8
_OP_MESSAGE = int(Opcode.MESSAGE)
# opcode, record length, channel id, records length (MCAP MessageIndex record, then records)
_MESSAGE_INDEX_HEADER = struct.Struct("<BQHI")
_FOOTER_CRC_PREFIX = struct.Struct("<BQQQ")  # the Footer's bytes covered by its summary CRC
_BIG_ENDIAN = sys.byteorder == "big"  # MCAP is little-endian
RESERVE_SUFFIX = ".reserve"
# Summary size bound per chunk or metadata index (a ChunkIndex with 16 channels is ~250 B),
# and slack for the statistics, summary offsets and footer.
RESERVE_PER_INDEX_BYTES = 600
RESERVE_SLACK_BYTES = 8 * 1024


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def _record_bytes(*records: McapRecord) -> bytes:
    builder: Any = RecordBuilder()  # mcap's builder is untyped
    for record in records:
        record.write(builder)
    data: bytes = builder.end()
    return data


class FlightWriter:
    """Writes one flight; thread-safe (the link's thread and the event loop both write)."""

    def __init__(
        self,
        path: Path,
        *,
        flush_interval_s: float = 1.0,
        chunk_size_bytes: int = 4 * 1024 * 1024,
        on_error: Callable[[OSError], None] | None = None,
    ) -> None:
        self.path = path
        self.flush_interval_s = flush_interval_s
        self.chunk_size_bytes = chunk_size_bytes
        self.on_error = on_error
        self.error: OSError | None = None  # the write error that stopped the writer
        self.finalised = False  # the file ends with its summary and footer (a valid MCAP)
        self._lock = threading.Lock()
        # Unbuffered: a write error surfaces at the write that failed (module docstring).
        self._file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed in close()
        self._offset = 0  # bytes written to the file, whole records only
        self._schemas: list[Schema] = []
        self._channels: list[Channel] = []
        self._channel_ids: dict[str, int] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._defs_bytes = 0  # Schema and Channel records: the summary repeats them
        # the chunk in progress: Message records, and per channel (log_time, offset) pairs
        self._chunk = bytearray()
        self._chunk_index: dict[int, array[int]] = {}
        self._chunk_start = self._chunk_end = 0
        self._t_first = self._t_last = 0
        self._counts = [0] * 65536  # messages per channel id (u16), also the next sequence
        self.message_count = 0
        self.written_message_count = 0  # of those, in whole chunks handed to the OS
        self._last_flush_s = time.monotonic()
        self.closed = False
        self._reserve_path = path.with_name(path.name + RESERVE_SUFFIX)
        self._reserve: Any = None
        self._reserve_size = 0
        try:
            self._write_header()
            self._reserve = open(self._reserve_path, "wb", buffering=0)  # noqa: SIM115
            self._grow_reserve()
        except OSError:
            self._release_reserve()
            self._file.close()
            raise

    def _write_header(self) -> None:
        self._write(MAGIC + _record_bytes(Header(profile=PROFILE, library=LIBRARY)))
        schema_ids: dict[str, int] = {}
        for topic, (name, schema) in schemas.TOPIC_SCHEMAS.items():
            if name not in schema_ids:
                schema_ids[name] = self._add_schema(name, _dumps(schema))
            self._add_channel(topic, schemas.MESSAGE_ENCODING, schema_ids[name], {})
        self._add_channel(
            schemas.TOPIC_RAW,
            schemas.RAW_MAVLINK_ENCODING,
            0,
            {"description": "every MAVLink frame received, bytes as received"},
        )

    # ------------------------------------------------------------------ records
    def _write(self, data: bytes) -> None:
        """All of ``data`` or OSError (an unbuffered write may be short: write the rest)."""
        view = memoryview(data)
        while view:
            n = self._file.write(view)
            if not n:  # the OS took nothing and said nothing: as full as ENOSPC
                raise OSError(28, "No space left on device (short write)")
            view = view[n:]
        self._offset += len(data)

    def _add_schema(self, name: str, data: bytes) -> int:
        schema = Schema(
            id=len(self._schemas) + 1, data=data, encoding=schemas.SCHEMA_ENCODING, name=name
        )
        self._schemas.append(schema)
        record = _record_bytes(schema)
        self._write(record)
        self._defs_bytes += len(record)
        return schema.id

    def _add_channel(
        self, topic: str, encoding: str, schema_id: int, metadata: dict[str, str]
    ) -> None:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=encoding,
            schema_id=schema_id,
            metadata=metadata,
        )
        self._channels.append(channel)
        self._channel_ids[topic] = channel.id
        record = _record_bytes(channel)
        self._write(record)
        self._defs_bytes += len(record)

    # ------------------------------------------------------------------ messages
    def write_raw(self, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        self._add(self._channel_ids[schemas.TOPIC_RAW], data, log_time_ns, publish_time_ns)

    def write_text(self, topic: str, text: str, log_time_ns: int, publish_time_ns: int) -> None:
        """A message already encoded as JSON text (``recorder.topics``)."""
        self._add(self._channel_ids[topic], text.encode(), log_time_ns, publish_time_ns)

    def write_json(self, topic: str, obj: Any, log_time_ns: int, publish_time_ns: int) -> None:
        self._add(self._channel_ids[topic], _dumps(obj), log_time_ns, publish_time_ns)

    def _add(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        # The receive thread's hottest code: one pack per message, the rest at chunk end.
        with self._lock:
            if self.closed:
                return
            counts = self._counts
            seq = counts[channel_id]
            counts[channel_id] = seq + 1
            chunk = self._chunk
            if not chunk:
                self._chunk_start = self._chunk_end = log_time_ns
            elif log_time_ns < self._chunk_start:
                self._chunk_start = log_time_ns
            elif log_time_ns > self._chunk_end:
                self._chunk_end = log_time_ns
            index = self._chunk_index.get(channel_id)
            if index is None:
                index = self._chunk_index[channel_id] = array("Q")
            index.append(log_time_ns)
            index.append(len(chunk))
            chunk += _MESSAGE_HEADER.pack(
                _OP_MESSAGE,
                _MESSAGE_FIXED_BYTES + len(data),
                channel_id,
                seq,
                log_time_ns,
                publish_time_ns,
            )
            chunk += data
            if self.message_count == 0:
                self._t_first = self._t_last = log_time_ns
            elif log_time_ns < self._t_first:
                self._t_first = log_time_ns
            elif log_time_ns > self._t_last:
                self._t_last = log_time_ns
            self.message_count += 1
            if not (
                len(chunk) > self.chunk_size_bytes
                # Checking the clock on every message costs more than it is worth: every
                # 32nd (at >= 100 msg/s well under the flush interval; tick() covers silence).
                or (
                    (self.message_count & 31 == 0 or self.flush_interval_s <= 0.0)
                    and time.monotonic() - self._last_flush_s >= self.flush_interval_s
                )
            ):
                return
            failed = self._guarded_locked(self._finish_chunk_locked)
        if failed is not None:
            self._notify(failed)

    def _finish_chunk_locked(self) -> None:
        """The chunk in progress as a zstd Chunk record and its MessageIndexes, to the OS."""
        if not self._chunk:
            return
        data = bytes(self._chunk)
        compressed = zstandard.compress(data)
        chunk_start = self._offset
        chunk_bytes = _record_bytes(
            Chunk(
                compression="zstd",
                data=compressed,
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                uncompressed_crc=zlib.crc32(data),
                uncompressed_size=len(data),
            )
        )
        index_start = chunk_start + len(chunk_bytes)
        index_parts: list[bytes] = []
        index_offsets: dict[int, int] = {}
        length = 0
        for channel_id, pairs in self._chunk_index.items():
            index_offsets[channel_id] = index_start + length
            if _BIG_ENDIAN:
                pairs.byteswap()
            records = pairs.tobytes()  # (log_time, offset) u64 pairs
            head = _MESSAGE_INDEX_HEADER.pack(
                int(Opcode.MESSAGE_INDEX), 2 + 4 + len(records), channel_id, len(records)
            )
            index_parts += (head, records)
            length += len(head) + len(records)
        self._write(chunk_bytes + b"".join(index_parts))
        self._chunk_indexes.append(
            ChunkIndex(
                message_start_time=self._chunk_start,
                message_end_time=self._chunk_end,
                chunk_start_offset=chunk_start,
                chunk_length=len(chunk_bytes),
                message_index_offsets=index_offsets,
                message_index_length=length,
                compression="zstd",
                compressed_size=len(compressed),
                uncompressed_size=len(data),
            )
        )
        self._chunk = bytearray()
        self._chunk_index = {}
        self._last_flush_s = time.monotonic()
        self.written_message_count = self.message_count  # survives a kill -9 from here on
        self._grow_reserve()

    # ------------------------------------------------------------------ the summary's room
    def _grow_reserve(self) -> None:
        """Keep the reserve at least as large as the summary (OSError when it cannot grow:
        the disk is full, and the reserve still holds the room for the summary so far)."""
        needed = (
            self._defs_bytes
            + RESERVE_PER_INDEX_BYTES * (len(self._chunk_indexes) + len(self._metadata_indexes))
            + RESERVE_SLACK_BYTES
        )
        if self._reserve is None or needed <= self._reserve_size:
            return
        size = 2 * needed
        allocate = getattr(os, "posix_fallocate", None)
        if allocate is not None:
            allocate(self._reserve.fileno(), 0, size)
        else:  # no fallocate (macOS): zeros take the room as well
            self._reserve.seek(self._reserve_size)
            self._reserve.write(bytes(size - self._reserve_size))
        self._reserve_size = size

    def _release_reserve(self) -> None:
        if self._reserve is not None:
            with contextlib.suppress(OSError):
                self._reserve.close()
            self._reserve = None
        with contextlib.suppress(FileNotFoundError):
            self._reserve_path.unlink()

    def tick(self) -> None:
        """Finish a chunk that waits since ``flush_interval_s`` (called by a timer when the
        vehicle is silent, so the last second is on disk even without new messages)."""
        failed = None
        with self._lock:
            if (
                not self.closed
                and self._chunk
                and time.monotonic() - self._last_flush_s >= self.flush_interval_s
            ):
                failed = self._guarded_locked(self._finish_chunk_locked)
        if failed is not None:
            self._notify(failed)

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """A Metadata record, on disk at once (after the messages before it)."""

        def write() -> None:
            self._finish_chunk_locked()
            metadata = {k: str(v) for k, v in data.items()}
            record = _record_bytes(Metadata(name=name, metadata=metadata))
            offset = self._offset
            self._write(record)
            self._metadata_indexes.append(
                MetadataIndex(offset=offset, length=len(record), name=name)
            )

        with self._lock:
            if self.closed:
                return
            failed = self._guarded_locked(write)
        if failed is not None:
            self._notify(failed)

    # ------------------------------------------------------------------ write errors
    def _guarded_locked(self, write: Callable[[], None]) -> OSError | None:
        """Run ``write``; on OSError stop the writer (module docstring) and return the error."""
        try:
            write()
        except OSError as exc:
            self._fail_locked(exc)
            return exc
        return None

    def _fail_locked(self, exc: OSError) -> None:
        self.error = exc
        self.closed = True
        # The chunk that was not written: its messages are not in the file.
        for channel_id, pairs in self._chunk_index.items():
            n = len(pairs) // 2
            self._counts[channel_id] -= n
            self.message_count -= n
        self._chunk = bytearray()
        self._chunk_index = {}
        indexes = self._chunk_indexes
        self._t_first = min((c.message_start_time for c in indexes), default=0)
        self._t_last = max((c.message_end_time for c in indexes), default=0)
        self._release_reserve()  # the summary's room
        try:
            self._truncate()  # the torn record off
            self._write(self._summary_bytes())
            self.finalised = True
        except OSError:
            with contextlib.suppress(OSError):
                self._truncate()  # ends at its last whole record: recovery can finish it
        with contextlib.suppress(OSError):
            self._file.close()

    def _truncate(self) -> None:
        os.ftruncate(self._file.fileno(), self._offset)
        self._file.seek(self._offset)

    def _notify(self, exc: OSError) -> None:
        if self.on_error is not None:
            self.on_error(exc)

    # ------------------------------------------------------------------ summary
    def close(self) -> None:
        """Finish the last chunk and write the summary section and footer (on a write error
        the file is finished as far as it goes: ``error``, ``finalised``, ``on_error``)."""

        def finish() -> None:
            self._finish_chunk_locked()
            self._write(self._summary_bytes())
            self.finalised = True
            self._file.close()
            self._release_reserve()

        with self._lock:
            if self.closed:
                return
            self.closed = True
            failed = self._guarded_locked(finish)
        if failed is not None:
            self._notify(failed)

    def _summary_bytes(self) -> bytes:
        """DataEnd, the summary section and the Footer, for the records written so far."""
        data_end = _record_bytes(DataEnd(data_section_crc=0))  # 0: no data CRC
        summary_start = self._offset + len(data_end)
        statistics = Statistics(
            message_count=self.message_count,
            schema_count=len(self._schemas),
            channel_count=len(self._channels),
            attachment_count=0,
            metadata_count=len(self._metadata_indexes),
            chunk_count=len(self._chunk_indexes),
            message_start_time=self._t_first,
            message_end_time=self._t_last,
            channel_message_counts={
                c.id: self._counts[c.id] for c in self._channels if self._counts[c.id]
            },
        )
        groups: list[tuple[Opcode, list[Any]]] = [
            (Opcode.SCHEMA, self._schemas),
            (Opcode.CHANNEL, self._channels),
            (Opcode.STATISTICS, [statistics]),
            (Opcode.CHUNK_INDEX, self._chunk_indexes),
            (Opcode.METADATA_INDEX, self._metadata_indexes),
        ]
        summary = b""
        offsets: list[SummaryOffset] = []
        for opcode, records in groups:
            group = _record_bytes(*records)
            offsets.append(
                SummaryOffset(
                    group_opcode=opcode,
                    group_start=summary_start + len(summary),
                    group_length=len(group),
                )
            )
            summary += group
        summary_offset_start = summary_start + len(summary)
        summary += _record_bytes(*offsets)
        crc = zlib.crc32(
            _FOOTER_CRC_PREFIX.pack(
                int(Opcode.FOOTER), 8 + 8 + 4, summary_start, summary_offset_start
            ),
            zlib.crc32(summary),
        )
        footer = Footer(
            summary_start=summary_start,
            summary_offset_start=summary_offset_start,
            summary_crc=crc,
        )
        return data_end + summary + _record_bytes(footer) + MAGIC
