"""Crash recovery: truncated MCAPs rewritten whole; files that are not MCAP left untouched.

``recover_file(path)`` reads a recording record by record with the mcap library's
``StreamReader`` (no summary, no index needed) until the first record that cannot be read: the
torn chunk at the end, written in the last second before the kill (or the write error). Everything
before it (header, schemas, channels, every message of the complete chunks, metadata) is written
to ``<name>.recovering`` next to it, which then replaces the original (``os.replace``: the file is
whole at any moment); if that fails (the disk is full), the temporary file is removed and the
original stays as it was. A file that does not start with the MCAP magic and a Header record is
not an MCAP: ``NotMcapError``, and the file is not touched.

``recover_directory`` applies it at start-up to every interrupted recording (see its docstring).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import logging
import os
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.records import Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from voliro_gcs.catalog import FlightCatalog
from voliro_gcs.recorder.writer import LIBRARY, MAGIC, PROFILE, RESERVE_SUFFIX

log = logging.getLogger(__name__)

FLIGHT_ID_RE = re.compile(r"^[0-9]{8}T[0-9]{6}Z-[0-9a-f]{6}$")
TMP_SUFFIX = ".recovering"


class NotMcapError(ValueError):
    """The file does not start as an MCAP (magic and Header record): it is left untouched."""


@dataclass(frozen=True)
class RecoveryStats:
    messages: int
    channels: int
    metadata: int
    complete: bool  # the original already had a footer (nothing was lost)


@dataclass
class RecoveryResult:
    """What ``recover_directory`` did: recovered flight ids, and the candidate files it left
    alone because they are not MCAP (names inside the flights directory)."""

    recovered: list[str] = field(default_factory=list)
    unrecognised: list[str] = field(default_factory=list)


def _check_mcap(path: Path) -> None:
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        if head != MAGIC:
            raise NotMcapError(f"{path.name} does not start with the MCAP magic bytes")
        try:
            first = next(iter(StreamReader(f, skip_magic=True).records))
        except Exception as exc:
            raise NotMcapError(f"{path.name}: no MCAP Header record ({exc})") from exc
        if not isinstance(first, Header):
            raise NotMcapError(f"{path.name}: the first record is not an MCAP Header")


def recover_file(path: str | Path) -> RecoveryStats:
    """Rewrite ``path`` in place as a valid MCAP holding every readable record.

    Raises NotMcapError (file untouched) when ``path`` is not an MCAP, OSError when the
    rewrite cannot be written (file untouched, no temporary file left)."""
    path = Path(path)
    _check_mcap(path)
    tmp = path.with_name(path.name + TMP_SUFFIX)
    try:
        stats = _rewrite(path, tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    return stats


def _rewrite(path: Path, tmp: Path) -> RecoveryStats:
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
        except OSError:
            raise  # our own write failing is not a torn record
        except Exception as exc:  # the torn tail: any decode error ends the readable part
            log.info("%s: stopped reading at a torn record (%s: %s)", path, type(exc).__name__, exc)
        writer.finish()
        dst.flush()
        os.fsync(dst.fileno())
    return RecoveryStats(
        messages=messages, channels=len(channel_ids), metadata=metadata, complete=complete
    )


def has_footer(path: Path) -> bool:
    """The file ends with the MCAP footer magic (a finished recording)."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() < 2 * len(MAGIC):
                return False
            f.seek(-len(MAGIC), os.SEEK_END)
            return f.read() == MAGIC
    except OSError:
        return False


def recover_directory(
    flights_dir: Path,
    catalog: FlightCatalog,
    summarise: Callable[[str, Path, str], None] | None,
) -> RecoveryResult:
    """Make every interrupted recording a valid, catalogued MCAP.

    Candidates: flights the catalog lists as "recording" (the process died before ``stop``),
    flights in "error" whose file has no footer (a write error that left no room for it), and
    ``<flight id>.mcap`` files the catalog does not know. A recovered flight is catalogued as
    "recovered" ("error" ones stay "error"), with its summary through ``summarise(id, path,
    status)`` when given. A candidate that is not an MCAP is left untouched, listed in
    ``unrecognised`` and logged; its catalog row (if any) turns "error". Leftover temporary
    files of an earlier recovery or recording (``*.mcap.recovering``, ``*.mcap.reserve``) are
    removed first.
    """
    result = RecoveryResult()
    candidates: dict[str, tuple[Path, str]] = {}
    for flight in catalog.list(status="recording"):
        candidates[flight.id] = (catalog.path_of(flight.id), "recovered")
    for flight in catalog.list(status="error"):
        path = catalog.path_of(flight.id)
        if path.is_file() and not has_footer(path):
            candidates[flight.id] = (path, "error")
    known = catalog.known_paths()
    if flights_dir.is_dir():
        leftovers = [
            *flights_dir.glob("*.mcap" + TMP_SUFFIX),
            *flights_dir.glob("*.mcap" + RESERVE_SUFFIX),
        ]
        for tmp in sorted(leftovers):
            log.warning("removing %s, left by an interrupted recording or recovery", tmp)
            with contextlib.suppress(OSError):
                tmp.unlink()
        for path in sorted(flights_dir.glob("*.mcap")):
            if path.resolve() not in known and FLIGHT_ID_RE.match(path.stem):
                candidates[path.stem] = (path, "recovered")
    for flight_id, (path, status) in candidates.items():
        in_catalog = catalog.get(flight_id) is not None
        if not path.is_file():
            log.warning("flight %s: file %s is gone; dropping it from the catalog", flight_id, path)
            with contextlib.suppress(Exception):
                catalog.update(flight_id, status="recovered", size_bytes=0)
            continue
        try:
            stats = recover_file(path)
        except NotMcapError as exc:
            log.warning("left %s untouched: it is not an MCAP recording (%s)", path, exc)
            result.unrecognised.append(path.name)
            if in_catalog:
                catalog.update(flight_id, status="error", size_bytes=path.stat().st_size)
            continue
        except Exception as exc:
            log.error("flight %s: %s could not be recovered: %s", flight_id, path, exc)
            continue
        if not in_catalog:
            catalog.add(flight_id, path, _started_from_id(flight_id))
        log.warning("flight %s recovered: %d messages kept", flight_id, stats.messages)
        if summarise is not None:  # the status together with its summary metrics
            summarise(flight_id, path, status)
        else:
            catalog.update(flight_id, status=status, size_bytes=path.stat().st_size)
        result.recovered.append(flight_id)
    return result


def _started_from_id(flight_id: str) -> dt.datetime:
    return dt.datetime.strptime(flight_id.split("-")[0], "%Y%m%dT%H%M%SZ").replace(tzinfo=dt.UTC)
