"""The vehicle's text messages: STATUSTEXT chunks reassembled, kept in a bounded ring.

MAVLink 2 STATUSTEXT (common.xml): ``text`` is char[50]; ``id`` 0 means the message is this
one chunk, any other ``id`` is shared by the chunks of one long message, numbered from 0 by
``chunk_seq``, and a NUL in ``text`` marks the last chunk. A message whose length is a whole
number of chunks has no NUL, so, as QGroundControl does (StatusTextHandler: one pending
message per component, 1 s timer, " ... " for what is missing), a pending message is
emitted after ``CHUNK_TIMEOUT_S`` without its end, or when the component starts another id.
The text bytes are joined before decoding (UTF-8 may be split across chunks).

``VehicleMessages`` keeps the last ``capacity`` messages, each numbered by a sequence number
of the ground station (``seq``, from 1, never reused), which ``since(seq)`` pages on
(``GET /api/messages?since=``, the telemetry frames). The tracker feeds it (``on_statustext``,
``tick``) in the link's receive thread; ``just_completed`` holds what the latest applied
message completed, for the recorder after it (foxglove.Log on /vehicle/log).
"""

from __future__ import annotations

import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from pydantic import BaseModel, Field

TEXT_LEN = 50  # STATUSTEXT.text, char[50]
CHUNK_TIMEOUT_S = 1.0  # QGroundControl's chunked-statustext timer
MISSING = " ... "  # in place of chunks that never came (QGroundControl's marker)
DEFAULT_CAPACITY = 500
# MAV_SEVERITY (common.xml), 0 the most severe.
SEVERITY_NAMES = ("emergency", "alert", "critical", "error", "warning", "notice", "info", "debug")


class VehicleMessage(BaseModel):
    """One message of the vehicle (docs/api.md "Vehicle messages")."""

    seq: int = Field(description="ground-station sequence number, from 1, increasing")
    time_unix_s: float = Field(description="wall-clock time the message was complete")
    boot_time_ms: int = Field(description="the vehicle's boot time when it arrived")
    severity: int = Field(description="MAV_SEVERITY: 0 emergency .. 7 debug")
    severity_name: str
    text: str
    component: int = Field(description="MAVLink component id of the sender")
    incomplete: bool = Field(
        default=False, description="chunks were missing (timed out); ' ... ' marks the gaps"
    )


def text_bytes(msg: Any) -> bytes:
    """The 50 raw bytes of STATUSTEXT.text (pymavlink's ``text`` is ASCII-decoded and cut at
    the NUL; the payload keeps UTF-8 and tells whether a NUL was there)."""
    payload = msg.get_payload() if hasattr(msg, "get_payload") else None
    if payload:
        return bytes(payload[1 : 1 + TEXT_LEN]).ljust(TEXT_LEN, b"\0")
    text = msg.text if isinstance(msg.text, bytes) else str(msg.text).encode("utf-8")
    return text[:TEXT_LEN].ljust(TEXT_LEN, b"\0")


@dataclass
class _Pending:
    text_id: int
    severity: int
    started_s: float
    chunks: dict[int, bytes] = field(default_factory=dict)


@dataclass(frozen=True)
class Assembled:
    severity: int
    text: str
    component: int
    incomplete: bool


class StatusTextAssembler:
    """Chunked STATUSTEXT -> whole messages, one pending message per sending component."""

    def __init__(self, timeout_s: float = CHUNK_TIMEOUT_S) -> None:
        self.timeout_s = timeout_s
        self._pending: dict[int, _Pending] = {}

    @property
    def pending(self) -> bool:
        return bool(self._pending)

    def feed(
        self, component: int, severity: int, raw: bytes, text_id: int, chunk_seq: int,
        now_s: float,
    ) -> list[Assembled]:  # fmt: skip
        """One STATUSTEXT; returns the messages it completes (0, 1 or 2)."""
        out: list[Assembled] = []
        last = b"\0" in raw
        chunk = raw.split(b"\0", 1)[0]
        if text_id == 0:
            return [Assembled(severity, _decode(chunk), component, False)]
        pend = self._pending.get(component)
        if pend is not None and pend.text_id != text_id:
            out.append(self._emit(component, complete=False))  # another message started
            pend = None
        if pend is None:
            pend = self._pending[component] = _Pending(text_id, severity, now_s)
        pend.chunks[chunk_seq] = chunk
        if last:
            out.append(self._emit(component, complete=True))
        return out

    def expire(self, now_s: float) -> list[Assembled]:
        """Pending messages older than the timeout, as far as they came."""
        old = [c for c, p in self._pending.items() if now_s - p.started_s >= self.timeout_s]
        return [self._emit(c, complete=False) for c in old]

    def end_all(self) -> list[Assembled]:
        """Every pending message as if its end had come: PX4 sends a text of whole chunks
        without a closing one (MavlinkStreamStatustext), so a caller that knows no more is
        coming takes what it has as whole (gaps are still marked)."""
        return [self._emit(c, complete=True) for c in list(self._pending)]

    def _emit(self, component: int, complete: bool) -> Assembled:
        pend = self._pending.pop(component)
        end = max(pend.chunks) + 1
        parts: list[str] = []
        data = b""
        gaps = False
        for seq in range(end):  # contiguous runs decoded together (UTF-8 across chunks)
            if seq in pend.chunks:
                data += pend.chunks[seq]
                continue
            gaps = True
            parts.append(_decode(data))
            parts.append(MISSING)
            data = b""
        parts.append(_decode(data))
        if not complete:
            parts.append(MISSING)
        text = "".join(parts).strip()
        return Assembled(pend.severity, text, component, gaps or not complete)


def _decode(data: bytes) -> str:
    return data.decode("utf-8", "replace")


class VehicleMessages:
    """The ring of the vehicle's messages (thread-safe; fed from the receive thread)."""

    def __init__(self, capacity: int = DEFAULT_CAPACITY) -> None:
        self._ring: deque[VehicleMessage] = deque(maxlen=capacity)
        self._lock = threading.Lock()
        self._assembler = StatusTextAssembler()
        self.latest_seq = 0
        self.just_completed: list[VehicleMessage] = []  # by the latest applied message

    def on_statustext(self, msg: Any, boot_time_ms: int, now_s: float | None = None) -> None:
        """Apply one STATUSTEXT of the vehicle (``now_s`` monotonic, for the chunk timeout)."""
        now = time.monotonic() if now_s is None else now_s
        component = int(msg.get_srcComponent()) if hasattr(msg, "get_srcComponent") else 0
        done = self._assembler.feed(
            component, int(msg.severity), text_bytes(msg), int(getattr(msg, "id", 0) or 0),
            int(getattr(msg, "chunk_seq", 0) or 0), now,
        )  # fmt: skip
        self._store(done, boot_time_ms)

    def tick(self, boot_time_ms: int, now_s: float | None = None) -> None:
        """Emit the chunked messages that timed out; clears ``just_completed`` first."""
        if self.just_completed:
            self.just_completed = []
        if self._assembler.pending:
            now = time.monotonic() if now_s is None else now_s
            self._store(self._assembler.expire(now), boot_time_ms)

    def _store(self, done: list[Assembled], boot_time_ms: int) -> None:
        if not done:
            return
        wall = time.time()
        with self._lock:
            for a in done:
                self.latest_seq += 1
                sev = min(max(a.severity, 0), len(SEVERITY_NAMES) - 1)
                m = VehicleMessage(
                    seq=self.latest_seq, time_unix_s=wall, boot_time_ms=boot_time_ms,
                    severity=a.severity, severity_name=SEVERITY_NAMES[sev], text=a.text,
                    component=a.component, incomplete=a.incomplete,
                )  # fmt: skip
                self._ring.append(m)
                self.just_completed = [*self.just_completed, m]

    def since(self, seq: int = 0, limit: int | None = None) -> list[VehicleMessage]:
        """The kept messages after ``seq``, oldest first (the last ``limit`` of them)."""
        with self._lock:
            out = [m for m in self._ring if m.seq > seq]
        return out[-limit:] if limit else out
