"""Rewrite a truncated MCAP (the recorder was killed) into a valid one.

The file is read record by record with the mcap library's ``StreamReader`` (no summary, no
index needed) until the first record that cannot be read: the torn chunk at the end, written
in the last second before the kill. Everything before it (header, schemas, channels, every
message of the complete chunks, metadata) is written to a new MCAP next to it, which then
replaces the original (``os.replace``: the file is whole at any moment).
"""

from __future__ import annotations

import logging
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from voliro_gcs.recorder.writer import LIBRARY, PROFILE

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RecoveryStats:
    messages: int
    channels: int
    metadata: int
    complete: bool  # the original already had a footer (nothing was lost)


def recover_file(path: str | Path) -> RecoveryStats:
    """Rewrite ``path`` in place as a valid MCAP holding every readable record."""
    path = Path(path)
    tmp = path.with_name(path.name + ".recovering")
    messages = metadata = 0
    complete = False
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    with open(path, "rb") as src, open(tmp, "wb") as dst:
        writer: Any = Writer(dst, compression=CompressionType.ZSTD)
        writer.start(profile=PROFILE, library=LIBRARY + " (recovered)")
        reader = StreamReader(src, skip_magic=False, validate_crcs=True)
        try:
            for record in reader.records:
                if isinstance(record, Schema):
                    if record.id not in schema_ids:
                        schema_ids[record.id] = writer.register_schema(
                            record.name, record.encoding, record.data
                        )
                elif isinstance(record, Channel):
                    if record.id not in channel_ids:
                        channel_ids[record.id] = writer.register_channel(
                            record.topic,
                            record.message_encoding,
                            schema_ids.get(record.schema_id, 0),
                            dict(record.metadata),
                        )
                elif isinstance(record, Message):
                    channel = channel_ids.get(record.channel_id)
                    if channel is None:
                        continue
                    writer.add_message(
                        channel, record.log_time, record.data, record.publish_time, record.sequence
                    )
                    messages += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                    metadata += 1
            complete = True
        except Exception as exc:  # the torn tail: any decode error ends the readable part
            log.info("%s: stopped reading at a torn record (%s: %s)", path, type(exc).__name__, exc)
        writer.finish()
    os.replace(tmp, path)
    return RecoveryStats(
        messages=messages, channels=len(channel_ids), metadata=metadata, complete=complete
    )
