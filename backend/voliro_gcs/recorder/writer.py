"""FlightWriter: one MCAP file, written crash-safe (small zstd chunks flushed about every 1 s).

Thin layer over ``mcap.writer.Writer``: registers the schemas and channels of
``recorder.schemas`` once, turns our JSON-able dicts into messages, and finalises the open
chunk when ``flush_interval_s`` has passed (so a ``kill -9`` loses at most that much; the
chunk is written and handed to the OS, which keeps it when the process dies).
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path
from typing import IO, Any, cast

from mcap.writer import CompressionType, Writer

from voliro_gcs.recorder import schemas

PROFILE = ""  # no ROS profile: JSON + raw MAVLink
LIBRARY = "voliro-gcs recorder"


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
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._channels: dict[str, int] = {}
        self._sequence: dict[int, int] = {}
        self._last_flush_s = time.monotonic()
        self._pending = False
        self.message_count = 0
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

    def write_json(self, topic: str, obj: Any, log_time_ns: int, publish_time_ns: int) -> None:
        self._add(self._channels[topic], _dumps(obj), log_time_ns, publish_time_ns)

    def _add(self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int) -> None:
        with self._lock:
            if self.closed:
                return
            seq = self._sequence.get(channel_id, 0)
            self._sequence[channel_id] = seq + 1
            self._writer.add_message(
                channel_id=channel_id,
                log_time=log_time_ns,
                data=data,
                publish_time=publish_time_ns,
                sequence=seq,
            )
            self.message_count += 1
            self._pending = True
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
            self._writer.finish()
            self._file.close()
