"""The endpoint's log download, as PX4's ``mavlink_log_handler``: LOG_REQUEST_LIST,
LOG_REQUEST_DATA, LOG_REQUEST_END and LOG_ERASE over the onboard ``LogStore``.

One transfer per link at a time; its LOG_DATA chunks go out from ``poll`` through a token
bucket in wall time (``LOG_DATA_BYTES_PER_S``, at most ``LOG_DATA_MAX_BURST`` chunks in one
poll), as QGroundControl and MAVSDK expect a steady stream they can re-request gaps of.
Details: docs/mavlink.md.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.px4 import LOG_DATA_CHUNK_BYTES

from voliro_sim.mavlink.link import Address, Handler, StatusSink, UdpLink, addressed_to_us
from voliro_sim.mavlink.onboard_log import LogEntry, LogStore

# LOG_DATA throughput per link in wall time and the burst allowed in one poll.
LOG_DATA_BYTES_PER_S = 2_000_000.0
LOG_DATA_MAX_BURST = 64


@dataclass
class _Transfer:
    entry: LogEntry
    data: bytes
    offset: int
    end: int
    to: Address


@dataclass
class _LinkTransfer:
    transfer: _Transfer | None = None
    tokens: float = 0.0  # bytes that may go out now
    wall_s: float = field(default_factory=time.monotonic)  # when the tokens were counted


class LogTransferService:
    """LOG_* messages of both links; ``poll(link)`` sends the link's due LOG_DATA."""

    def __init__(
        self,
        store: LogStore,
        links: Sequence[UdpLink],
        status: StatusSink,
        armed: Callable[[], bool],
    ) -> None:
        self._store = store
        self._status = status  # endpoint refusals (to every link and the onboard log)
        self._armed = armed  # no erase while armed: the open log is in the store
        self._links = {ln.name: _LinkTransfer() for ln in links}

    def handlers(self) -> dict[str, Handler]:
        return {
            "LOG_REQUEST_LIST": self._on_request_list,
            "LOG_REQUEST_DATA": self._on_request_data,
            "LOG_REQUEST_END": self._on_request_end,
            "LOG_ERASE": self._on_erase,
        }

    def _on_request_list(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        entries = self._store.entries()
        mav = link.mav
        if not entries:
            link.send(mav.log_entry_encode(0, 0, 0, 0, 0), to=addr)
            return
        last = entries[-1].id
        for e in entries:
            if msg.start <= e.id <= msg.end:
                link.send(
                    mav.log_entry_encode(e.id, len(entries), last, e.time_utc_s, e.size_bytes),
                    to=addr,
                )

    def _on_request_data(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        entry = next((e for e in self._store.entries() if e.id == msg.id), None)
        if entry is None:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"log {msg.id} does not exist")
            return
        lt = self._links[link.name]
        if lt.transfer is not None and lt.transfer.entry.path == entry.path:
            data = lt.transfer.data  # a re-request of a gap: no second read of the file
        else:
            data = entry.path.read_bytes()
        end = min(len(data), int(msg.ofs) + int(msg.count))
        lt.transfer = _Transfer(entry, data, int(msg.ofs), end, addr)
        if msg.ofs >= len(data):
            # Past the end: one empty chunk tells the client so.
            empty = [0] * LOG_DATA_CHUNK_BYTES
            link.send(link.mav.log_data_encode(entry.id, msg.ofs, 0, empty), to=addr)
            lt.transfer = None

    def poll(self, link: UdpLink) -> None:
        lt = self._links[link.name]
        now = time.monotonic()
        dt = now - lt.wall_s
        lt.wall_s = now
        tr = lt.transfer
        if tr is None:
            lt.tokens = 0.0
            return
        lt.tokens = min(
            lt.tokens + dt * LOG_DATA_BYTES_PER_S, LOG_DATA_MAX_BURST * LOG_DATA_CHUNK_BYTES
        )
        mav = link.mav
        while tr.offset < tr.end and lt.tokens >= LOG_DATA_CHUNK_BYTES:
            chunk = tr.data[tr.offset : min(tr.offset + LOG_DATA_CHUNK_BYTES, tr.end)]
            payload = list(chunk) + [0] * (LOG_DATA_CHUNK_BYTES - len(chunk))
            link.send(mav.log_data_encode(tr.entry.id, tr.offset, len(chunk), payload), to=tr.to)
            tr.offset += len(chunk)
            lt.tokens -= LOG_DATA_CHUNK_BYTES
        if tr.offset >= tr.end:
            lt.transfer = None

    def _on_request_end(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if addressed_to_us(msg):
            self._links[link.name].transfer = None

    def _on_erase(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        if self._armed():
            self._status(mavlink.MAV_SEVERITY_WARNING, "log erase refused: vehicle is armed")
            return
        for lt in self._links.values():
            lt.transfer = None
        n = self._store.erase()
        self._status(mavlink.MAV_SEVERITY_INFO, f"erased {n} onboard logs")
