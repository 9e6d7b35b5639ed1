"""FlightWriter: one MCAP file, written crash-safe (small zstd chunks flushed about every 1 s).

Thin layer over ``mcap.writer.Writer``: registers the schemas and channels of
``recorder.schemas`` once, turns our JSON-able dicts into messages, and finalises the open
chunk when ``flush_interval_s`` has passed (so a ``kill -9`` loses at most that much; the
chunk is written and handed to the OS, which keeps it when the process dies).
"""

from __future__ import annotations

import json
import struct
import threading
import time
from array import array
from pathlib import Path
from typing import IO, Any, cast

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.writer import CompressionType, Writer

from voliro_gcs.recorder import schemas

PROFILE = ""  # no ROS profile: JSON + raw MAVLink
LIBRARY = "voliro-gcs recorder"


# opcode, record length, channel id, sequence, log time, publish time (MCAP Message record)
_MESSAGE_HEADER = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED_BYTES = 2 + 4 + 8 + 8
_OP_MESSAGE = int(Opcode.MESSAGE)


class _MessageIndex:
    """A chunk's MessageIndex for one channel: (log_time, offset) pairs, packed in one go."""

    __slots__ = ("channel_id", "records")

    def __init__(self, channel_id: int) -> None:
        self.channel_id = channel_id
        self.records = array("Q")  # log_time, offset, log_time, offset, ...

    def write(self, stream: Any) -> None:  # a mcap RecordBuilder (untyped)
        stream.start_record(Opcode.MESSAGE_INDEX)
        stream.write2(self.channel_id)
        stream.write4(len(self.records) * 8)
        stream.write(self.records.tobytes())
        stream.finish_record()


class FastChunkBuilder:
    """Drop-in for mcap's ChunkBuilder that packs Message records with one ``struct.pack``.

    mcap's builder writes each field through a BytesIO (a dozen calls per message), which
    made the recorder the slowest part of the receive path. Same records, same indexes; the
    Writer still does compression, chunk/summary indexes and statistics. Installed by
    ``FlightWriter`` when the Writer has the expected private slot (mcap 1.x), else the
    library's own builder is kept.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.message_indices: dict[int, _MessageIndex] = {}
        self.message_start_time = 0
        self.message_end_time = 0
        self.num_messages = 0

    @property
    def count(self) -> int:
        return len(self._buf)

    def end(self) -> bytes:
        data = bytes(self._buf)
        self._buf = bytearray()
        return data

    def _record(self, record: Any) -> None:
        rb: Any = RecordBuilder()
        record.write(rb)
        self._buf += rb.end()

    def add_channel(self, channel: Any) -> None:
        self._record(channel)

    def add_schema(self, schema: Any) -> None:
        self._record(schema)

    def add_message(self, message: Any) -> None:
        """The ChunkBuilder interface (a mcap ``Message``)."""
        self.add(
            message.channel_id,
            message.sequence,
            message.log_time,
            message.publish_time,
            message.data,
        )

    def add(
        self, channel_id: int, sequence: int, log_time: int, publish_time: int, data: bytes
    ) -> None:
        if self.num_messages == 0 or log_time < self.message_start_time:
            self.message_start_time = log_time
        if log_time > self.message_end_time:
            self.message_end_time = log_time
        index = self.message_indices.get(channel_id)
        if index is None:
            index = self.message_indices[channel_id] = _MessageIndex(channel_id)
        buf = self._buf
        index.records.append(log_time)
        index.records.append(len(buf))
        buf += _MESSAGE_HEADER.pack(
            _OP_MESSAGE,
            _MESSAGE_FIXED_BYTES + len(data),
            channel_id,
            sequence,
            log_time,
            publish_time,
        )
        buf += data
        self.num_messages += 1

    def reset(self) -> None:
        self._buf = bytearray()
        self.message_indices = {}
        self.message_start_time = 0
        self.message_end_time = 0
        self.num_messages = 0


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


class FlightWriter:
    """Writes one flight; thread-safe (the link's thread and the event loop both write)."""

    def __init__(
        self,
        path: Path,
        *,
        flush_interval_s: float = 1.0,
        chunk_size_bytes: int = 4 * 1024 * 1024,
    ) -> None:
        self.path = path
        self.flush_interval_s = flush_interval_s
        self._lock = threading.Lock()
        self._file: IO[bytes] = open(path, "wb")  # noqa: SIM115 - closed in close()
        # mcap's Writer is untyped: hold it as Any (no narrowing to the untyped class).
        self._writer: Any = cast(
            Any, Writer(self._file, chunk_size=chunk_size_bytes, compression=CompressionType.ZSTD)
        )
        self.chunk_size_bytes = chunk_size_bytes
        # The fast path (see FastChunkBuilder) needs mcap 1.x's private slots; without them
        # every message goes through the public Writer.add_message.
        self._fast: FastChunkBuilder | None = None
        self._stats: Any = getattr(self._writer, "_Writer__statistics", None)
        if hasattr(self._writer, "_Writer__chunk_builder") and self._stats is not None:
            self._fast = FastChunkBuilder()
            self._writer._Writer__chunk_builder = self._fast
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._channels: dict[str, int] = {}
        self._last_flush_s = time.monotonic()
        self._pending = False
        self.message_count = 0
        self._t_first = 0
        self._t_last = 0
        self._counts = [0] * 65536  # per channel id (u16)
        self._seqs = [0] * 65536
        self.closed = False
        schema_ids: dict[str, int] = {}
        for topic, (name, schema) in schemas.TOPIC_SCHEMAS.items():
            if name not in schema_ids:
                schema_ids[name] = self._writer.register_schema(
                    name=name, encoding=schemas.SCHEMA_ENCODING, data=_dumps(schema)
                )
            self._channels[topic] = self._writer.register_channel(
                topic=topic, message_encoding=schemas.MESSAGE_ENCODING, schema_id=schema_ids[name]
            )
        self._channels[schemas.TOPIC_RAW] = self._writer.register_channel(
            topic=schemas.TOPIC_RAW,
            message_encoding=schemas.RAW_MAVLINK_ENCODING,
            schema_id=0,
            metadata={"description": "every MAVLink frame received, bytes as received"},
        )
        self._writer.flush()  # header, schemas and channels on disk at once

    def write_raw(self, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        self._add(self._channels[schemas.TOPIC_RAW], data, log_time_ns, publish_time_ns)

    def write_bytes(self, topic: str, text: str, log_time_ns: int, publish_time_ns: int) -> None:
        """A message already encoded as JSON text."""
        self._add(self._channels[topic], text.encode(), log_time_ns, publish_time_ns)

    def write_json(self, topic: str, obj: Any, log_time_ns: int, publish_time_ns: int) -> None:
        self._add(self._channels[topic], _dumps(obj), log_time_ns, publish_time_ns)

    def _add(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        with self._lock:
            if self.closed:
                return
            seqs = self._seqs
            seq = seqs[channel_id]
            seqs[channel_id] = seq + 1
            fast = self._fast
            if fast is not None:
                # What Writer.add_message + ChunkBuilder.add_message do, inlined (this is the
                # receive thread's hottest code); statistics go to the Writer at close.
                if self.message_count == 0:
                    self._t_first = log_time_ns
                if log_time_ns > self._t_last:
                    self._t_last = log_time_ns
                self._counts[channel_id] += 1
                if fast.num_messages == 0 or log_time_ns < fast.message_start_time:
                    fast.message_start_time = log_time_ns
                if log_time_ns > fast.message_end_time:
                    fast.message_end_time = log_time_ns
                index = fast.message_indices.get(channel_id)
                if index is None:
                    index = fast.message_indices[channel_id] = _MessageIndex(channel_id)
                buf = fast._buf
                records = index.records
                records.append(log_time_ns)
                records.append(len(buf))
                buf += _MESSAGE_HEADER.pack(
                    _OP_MESSAGE,
                    _MESSAGE_FIXED_BYTES + len(data),
                    channel_id,
                    seq,
                    log_time_ns,
                    publish_time_ns,
                )
                buf += data
                fast.num_messages += 1
                if len(buf) > self.chunk_size_bytes:
                    self._writer.flush()
            else:
                self._writer.add_message(
                    channel_id=channel_id,
                    log_time=log_time_ns,
                    data=data,
                    publish_time=publish_time_ns,
                    sequence=seq,
                )
            self.message_count += 1
            self._pending = True
            # Checking the clock on every message costs more than it is worth: every 32nd
            # (at >= 100 msg/s that is well under the flush interval; tick() covers silence).
            if self.message_count & 31 == 0 or self.flush_interval_s <= 0.0:
                self._maybe_flush_locked()

    def _maybe_flush_locked(self) -> None:
        now_s = time.monotonic()
        if now_s - self._last_flush_s >= self.flush_interval_s:
            self._writer.flush()  # finalises the chunk and flushes the file buffer to the OS
            self._last_flush_s = now_s
            self._pending = False

    def tick(self) -> None:
        """Flush a chunk that waits since ``flush_interval_s`` (called by a timer when the
        vehicle is silent, so the last second is on disk even without new messages)."""
        with self._lock:
            if not self.closed and self._pending:
                self._maybe_flush_locked()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        with self._lock:
            if self.closed:
                return
            self._writer.add_metadata(name, {k: str(v) for k, v in data.items()})
            self._writer.flush()

    def close(self) -> None:
        with self._lock:
            if self.closed:
                return
            self.closed = True
            if self._fast is not None and self.message_count:
                stats = self._stats
                stats.message_count = self.message_count
                stats.message_start_time = self._t_first
                stats.message_end_time = self._t_last
                for channel_id, n in enumerate(self._counts):
                    if n:
                        stats.channel_message_counts[channel_id] = n
            self._writer.finish()
            self._file.close()
