"""Logs: the vehicle's onboard logs over the MAVLink log protocol (LOG_REQUEST_LIST /
LOG_ENTRY, LOG_REQUEST_DATA / LOG_DATA, LOG_REQUEST_END), as QGroundControl downloads them.

LOG_DATA is collected in the receive thread (90 B chunks into the download's buffer) and the
download polls its progress, re-requesting the missing chunks when the data stall.
"""

from __future__ import annotations

import asyncio
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voliro_core.mavlink.px4 import LOG_DATA_CHUNK_BYTES

from voliro_gcs.link.errors import LinkTimeoutError, LogNotFoundError
from voliro_gcs.link.transport import MavlinkTransport, mavlink

PROGRESS_PERIOD_S = 0.1  # how often a download reports progress and checks for a stall


@dataclass(frozen=True)
class LogEntry:
    id: int
    time_utc: int  # UNIX seconds, 0 if the vehicle has no clock
    size_bytes: int


@dataclass
class LogDownload:
    """Progress of one onboard-log download (read from any thread)."""

    log_id: int
    size_bytes: int
    received_bytes: int = 0
    state: str = "running"  # "running" | "done" | "failed"
    message: str = ""
    _buffer: bytearray = field(default_factory=bytearray, repr=False)
    _have: bytearray = field(default_factory=bytearray, repr=False)  # one flag per 90 B chunk
    _last_rx_s: float = 0.0


class Logs:
    """Onboard-log list and downloads over ``transport``; keeps each download's progress."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self._downloads: dict[int, LogDownload] = {}
        transport.on_vehicle_message("LOG_DATA", self._on_log_data)

    async def get_entries(self, *, timeout_s: float = 2.0, retries: int = 2) -> list[LogEntry]:
        """The vehicle's onboard logs (LOG_REQUEST_LIST / LOG_ENTRY)."""
        tr = self.transport
        sysid, compid = tr.target()
        entries: dict[int, LogEntry] = {}
        num: int | None = None
        with tr.subscription(lambda m: m.get_type() == "LOG_ENTRY") as sub:
            for _ in range(retries + 1):
                tr.send(mavlink.MAVLink_log_request_list_message(sysid, compid, 0, 0xFFFF))
                deadline = time.monotonic() + timeout_s
                while (m := await tr.next_message(sub, deadline)) is not None:
                    num = int(m.num_logs)
                    if num == 0:
                        return []
                    entries[int(m.id)] = LogEntry(int(m.id), int(m.time_utc), int(m.size))
                    if len(entries) >= num:
                        return sorted(entries.values(), key=lambda e: e.id)
                    deadline = time.monotonic() + min(timeout_s, 0.5)
        if num is not None:
            return sorted(entries.values(), key=lambda e: e.id)
        raise LinkTimeoutError("no LOG_ENTRY answer to LOG_REQUEST_LIST")

    async def entry(self, log_id: int) -> LogEntry:
        """The vehicle's entry of log ``log_id`` (from the list); LogNotFoundError if none."""
        for e in await self.get_entries():
            if e.id == log_id:
                return e
        raise LogNotFoundError(f"the vehicle has no onboard log {log_id}")

    def _on_log_data(self, m: Any) -> None:
        dl = self._downloads.get(int(m.id))
        if dl is None or dl.state != "running":
            return
        ofs, count = int(m.ofs), int(m.count)
        if count == 0 or ofs >= dl.size_bytes:
            return
        chunk = ofs // LOG_DATA_CHUNK_BYTES
        end = min(ofs + count, dl.size_bytes)
        dl._buffer[ofs:end] = bytes(m.data[: end - ofs])
        if chunk < len(dl._have) and not dl._have[chunk]:
            dl._have[chunk] = 1
            dl.received_bytes += end - ofs
        dl._last_rx_s = time.monotonic()

    def status(self, log_id: int) -> LogDownload | None:
        """The progress of the latest download of ``log_id``, None if none was started."""
        return self._downloads.get(log_id)

    async def download(
        self,
        log_id: int,
        dest: str | Path,
        *,
        size_bytes: int | None = None,
        progress: Callable[[int, int], None] | None = None,
        stall_s: float = 0.5,
        retries: int = 10,
    ) -> LogDownload:
        """Download an onboard log to ``dest`` (LOG_REQUEST_DATA, re-requesting missing chunks).

        ``progress(received_bytes, size_bytes)`` is called about every 0.1 s. The file appears
        complete or not at all (written to ``dest.part``, then renamed).
        """
        tr = self.transport
        sysid, compid = tr.target()
        if size_bytes is None:
            size_bytes = (await self.entry(log_id)).size_bytes
        n_chunks = (size_bytes + LOG_DATA_CHUNK_BYTES - 1) // LOG_DATA_CHUNK_BYTES
        dl = LogDownload(
            log_id, size_bytes, _buffer=bytearray(size_bytes), _have=bytearray(n_chunks)
        )
        dl._last_rx_s = time.monotonic()
        self._downloads[log_id] = dl
        dest = Path(dest)
        try:
            tr.send(mavlink.MAVLink_log_request_data_message(sysid, compid, log_id, 0, 0xFFFFFFFF))
            attempts = 0
            while dl.received_bytes < size_bytes:
                await asyncio.sleep(PROGRESS_PERIOD_S)
                if progress is not None:
                    progress(dl.received_bytes, size_bytes)
                if time.monotonic() - dl._last_rx_s < stall_s:
                    continue
                attempts += 1
                if attempts > retries:
                    raise LinkTimeoutError(
                        f"log {log_id}: {dl.received_bytes} of {size_bytes} bytes "
                        f"after {retries} retries"
                    )
                for ofs, count in _missing_ranges(dl._have, size_bytes):
                    tr.send(
                        mavlink.MAVLink_log_request_data_message(sysid, compid, log_id, ofs, count)
                    )
                dl._last_rx_s = time.monotonic()
            tr.send(mavlink.MAVLink_log_request_end_message(sysid, compid))
            dest.parent.mkdir(parents=True, exist_ok=True)
            part = dest.with_name(dest.name + ".part")
            await asyncio.to_thread(part.write_bytes, bytes(dl._buffer))
            os.replace(part, dest)
            dl.state = "done"
            if progress is not None:
                progress(size_bytes, size_bytes)
            return dl
        except BaseException as exc:
            dl.state = "failed"
            dl.message = str(exc)
            raise


def _missing_ranges(have: bytearray, size_bytes: int) -> list[tuple[int, int]]:
    """(offset, count) byte ranges of the chunks not received yet, merged."""
    out: list[tuple[int, int]] = []
    start: int | None = None
    for i, flag in enumerate([*have, 1]):
        if not flag and start is None:
            start = i
        elif flag and start is not None:
            ofs = start * LOG_DATA_CHUNK_BYTES
            out.append((ofs, min(i * LOG_DATA_CHUNK_BYTES, size_bytes) - ofs))
            start = None
    return out
