"""Reading only some channels of an MCAP through its chunk and message indexes.

The mcap reader's ``iter_messages(topics=...)`` skips chunks without a wanted channel, but in
a chunk that has one it parses every record in Python (``breakup_chunk``), and a flight's
chunks hold all channels interleaved: the raw MAVLink channels, most of the messages, cost as
much as the report's own. Here each chunk with a wanted channel is decompressed once and its
MessageIndex records (MCAP spec: per channel, (log_time, offset) pairs into the uncompressed
chunk) locate the wanted messages, sliced out without looking at the others.

A chunk whose index lacks a wanted channel that it holds cannot exist (writers index every
channel of a chunk, ``ChunkIndex.message_index_offsets``); a file without chunk indexes or
without message indexes is read with the mcap reader, the same result more slowly.
"""

from __future__ import annotations

import io
import struct
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import numpy as np
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.reader import McapReader, make_reader
from mcap.records import Chunk, ChunkIndex
from mcap.stream_reader import get_chunk_data_stream
from mcap.summary import Summary
from msgspec import MsgspecError

from voliro_gcs.analysis.models import ReportError
from voliro_gcs.analysis.timeline import FloatArray

# Record framing (MCAP spec): opcode u8, length u64; a Message's body: channel_id u16,
# sequence u32, log_time u64, publish_time u64, data.
_RECORD_HEAD = 1 + 8
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_U64 = struct.Struct("<Q")
_MESSAGE_INDEX_HEAD = struct.Struct("<HI")  # channel_id, records length (bytes)


@contextmanager
def open_recording(path: Path) -> Iterator[tuple[IO[bytes], McapReader, Summary]]:
    """A flight recording opened with its summary; every way it can be unreadable (inside
    the caller's block too: a bad chunk, a bad record) is a ReportError naming the file."""
    if not path.is_file():
        raise ReportError(f"{path}: no such file")
    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            if summary is None or summary.statistics is None:
                raise ReportError(
                    f"{path}: MCAP without summary (an interrupted recording? recover it first)"
                )
            yield f, reader, summary
    except ReportError:
        raise
    except (McapError, MsgspecError, OSError, ValueError, KeyError, EOFError, struct.error) as exc:
        raise ReportError(
            f"{path}: not a readable MCAP flight recording ({type(exc).__name__}: {exc})"
        ) from exc


@dataclass
class TopicData:
    """One topic's messages: log times (ns) and payloads, in file order."""

    log_time_ns: list[int] = field(default_factory=list)
    data: list[bytes] = field(default_factory=list)

    def times_s(self, t0_ns: int) -> FloatArray:
        t = np.asarray(self.log_time_ns, dtype=np.int64)
        return np.asarray((t - t0_ns) * 1e-9, dtype=np.float64)


def read_topics(
    stream: IO[bytes],
    summary: Summary,
    topics: Iterable[str],
    progress: Callable[[float], None] | None = None,
) -> dict[str, TopicData]:
    """The messages of ``topics`` (topic -> TopicData; every asked topic present, maybe
    empty); ``progress(fraction)`` after each chunk. Raises the mcap reader's errors,
    ValueError or struct.error for a damaged file."""
    out = {t: TopicData() for t in topics}
    wanted = {cid: ch.topic for cid, ch in summary.channels.items() if ch.topic in out}
    chunks = [
        c for c in summary.chunk_indexes if any(cid in wanted for cid in c.message_index_offsets)
    ]
    if not summary.chunk_indexes or any(not c.message_index_offsets for c in summary.chunk_indexes):
        return _read_linear(stream, out, progress)
    chunks.sort(key=lambda c: c.chunk_start_offset)
    total = max(1, sum(c.chunk_length for c in chunks))
    done = 0
    for chunk in chunks:
        _read_chunk(stream, chunk, wanted, out)
        done += chunk.chunk_length
        if progress is not None:
            progress(done / total)
    return out


def _read_chunk(
    stream: IO[bytes], index: ChunkIndex, wanted: dict[int, str], out: dict[str, TopicData]
) -> None:
    stream.seek(index.chunk_start_offset)
    raw = stream.read(index.chunk_length + index.message_index_length)
    if len(raw) < index.chunk_length + index.message_index_length:
        raise ValueError(f"chunk at {index.chunk_start_offset}: the file ends inside it")
    chunk = Chunk.read(ReadDataStream(io.BytesIO(raw[_RECORD_HEAD : index.chunk_length])))
    if chunk.compression == "zstd":
        data = zstandard.decompress(chunk.data, chunk.uncompressed_size)
    elif chunk.compression == "":
        data = chunk.data
    else:  # lz4: the mcap library's own decompression
        chunk_stream, size = get_chunk_data_stream(chunk)
        data = chunk_stream.read(size)
    for cid, offset in index.message_index_offsets.items():
        topic_name = wanted.get(cid)
        if topic_name is None:
            continue
        at = offset - index.chunk_start_offset + _RECORD_HEAD
        got_cid, length = _MESSAGE_INDEX_HEAD.unpack_from(raw, at)
        if got_cid != cid:
            raise ValueError(f"chunk at {index.chunk_start_offset}: a foreign message index")
        pairs = np.frombuffer(raw, dtype="<u8", count=length // 8, offset=at + 6).reshape(-1, 2)
        topic = out[topic_name]
        topic.log_time_ns.extend(pairs[:, 0].tolist())
        unpack_len = _U64.unpack_from
        for off in pairs[:, 1].tolist():
            (rec_len,) = unpack_len(data, off + 1)
            start = off + _RECORD_HEAD + _MESSAGE_FIXED
            topic.data.append(data[start : off + _RECORD_HEAD + rec_len])


def _read_linear(
    stream: IO[bytes], out: dict[str, TopicData], progress: Callable[[float], None] | None
) -> dict[str, TopicData]:
    """Without indexes: the mcap reader, filtering by topic."""
    stream.seek(0)
    reader = make_reader(stream)
    for _schema, channel, message in reader.iter_messages(topics=list(out), log_time_order=False):
        topic = out[channel.topic]
        topic.log_time_ns.append(message.log_time)
        topic.data.append(message.data)
    if progress is not None:
        progress(1.0)
    return out
