"""Telemetry fan-out: the vehicle state built once per tick, the same JSON to every client.

One producer task (``TelemetryHub.run``, on the event loop) builds the ``VehicleState``
snapshot and its JSON when a frame falls due, and hands that one ``Frame`` to every WebSocket
client due for it. Clients asking for the same rate share one schedule (``FrameSchedule``), so
they get the same frames; each client's sender holds at most one frame, the latest
(``ClientSlot``): a client that does not read keeps only its own sender waiting (uvicorn holds
a send while the socket's buffer is full), never the producer or the other clients, and
costs no more memory the longer it stalls. ``/api/state`` serves the latest frame while it is
younger than ``TICK_S`` (or builds one), so N pollers cost one snapshot per tick, not N.

Before this, every client built its own snapshot and JSON per frame: 50 clients at 20 Hz
plus 50 REST requests per second took /api/state's p99 to 19 s (issue 11,
benchmarks/bench_load.py).
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from dataclasses import dataclass

from voliro_gcs.state.models import VehicleState

TICK_S = 0.02  # /api/state is at most this old (a 50 Hz vehicle's pose period)
PHASE_GAIN = 0.05  # fraction of the data's phase offset a schedule follows per frame


@dataclass(frozen=True)
class Frame:
    """One built vehicle state: ``body`` is its JSON, the bytes every client gets."""

    seq: int
    built_s: float  # time.monotonic()
    state: VehicleState
    body: str


class FrameSchedule:
    """The frame times of one rate: one frame per slot of 1/rate_hz.

    A frame goes out as soon as fresh vehicle data (a new pose) has arrived within the slot's
    window, else at the window's end, so frames come at the rate even when the vehicle is
    silent. The slot centres drift slowly (PHASE_GAIN) toward where the data arrives, so the
    frames lock onto the pose stream's phase and its clock drift; a fixed grid could sit just
    behind each pose and add up to a period of latency.
    """

    def __init__(self, rate_hz: float, now_s: float) -> None:
        self.rate_hz = rate_hz
        self.period_s = 1.0 / rate_hz
        self.centre_s = now_s + 0.5 * self.period_s
        self.unsent_fresh = False  # fresh data arrived since the last frame

    def next_due_s(self) -> float:
        """When this schedule next wants a frame if nothing else happens."""
        half = 0.5 * self.period_s
        return self.centre_s - half if self.unsent_fresh else self.centre_s + half

    def due(self, now_s: float) -> bool:
        return now_s >= self.next_due_s()

    def taken(self, now_s: float) -> None:
        """A frame went out at ``now_s``: on to the next slot."""
        if self.unsent_fresh:
            self.centre_s += self.period_s + PHASE_GAIN * (now_s - self.centre_s)
        else:
            self.centre_s += self.period_s
        self.unsent_fresh = False
        if now_s - self.centre_s > self.period_s:  # the loop stalled: restart the grid
            self.centre_s = now_s + 0.5 * self.period_s


class ClientSlot:
    """One WebSocket client's mailbox: the latest frame only (a queue of one)."""

    def __init__(self, rate_hz: float) -> None:
        self.rate_hz = rate_hz
        self.dropped = 0  # frames overwritten before the client's sender took them
        self._frame: Frame | None = None
        self._closed = False
        self._ready = asyncio.Event()

    def close(self) -> None:
        """The client went away: wake its sender (``next`` returns None)."""
        self._closed = True
        self._ready.set()

    def offer(self, frame: Frame) -> None:
        if self._frame is not None:
            self.dropped += 1
        self._frame = frame
        self._ready.set()

    async def next(self) -> Frame | None:
        """The latest frame, waiting for one if none is waiting; None once closed."""
        while self._frame is None and not self._closed:
            self._ready.clear()
            await self._ready.wait()
        if self._closed:
            return None
        frame, self._frame = self._frame, None
        return frame


class _RateGroup:
    def __init__(self, rate_hz: float, now_s: float) -> None:
        self.schedule = FrameSchedule(rate_hz, now_s)
        self.clients: set[ClientSlot] = set()


class TelemetryHub:
    """The producer: ``run()`` as a task; clients ``subscribe``; ``latest()`` for REST.

    ``build`` makes the current VehicleState; ``fresh`` is an event set when new vehicle data
    arrives (``StateNotifier``). Everything here runs on the event loop.
    """

    def __init__(self, build: Callable[[], VehicleState], fresh: asyncio.Event) -> None:
        self._build = build
        self._fresh = fresh
        self._groups: dict[float, _RateGroup] = {}
        self._latest: Frame | None = None
        self._stale = True  # something changed since the latest frame (see invalidate)
        self._wake = asyncio.Event()  # a new subscriber: recompute the next due time
        self._seq = 0
        self.frames_built = 0

    # ------------------------------------------------------------------ clients
    def subscribe(self, rate_hz: float) -> ClientSlot:
        slot = ClientSlot(rate_hz)
        group = self._groups.get(rate_hz)
        if group is None:
            group = self._groups[rate_hz] = _RateGroup(rate_hz, time.monotonic())
        group.clients.add(slot)
        self._wake.set()
        return slot

    def unsubscribe(self, slot: ClientSlot) -> None:
        group = self._groups.get(slot.rate_hz)
        if group is None:
            return
        group.clients.discard(slot)
        if not group.clients:
            del self._groups[slot.rate_hz]

    def client_slots(self) -> list[ClientSlot]:
        return [slot for g in self._groups.values() for slot in g.clients]

    # ------------------------------------------------------------------ REST
    def latest(self) -> Frame:
        """A frame at most ``TICK_S`` old (and newer than the last ``invalidate``)."""
        frame = self._latest
        if frame is None or self._stale or time.monotonic() - frame.built_s > TICK_S:
            frame = self._make()
        return frame

    def invalidate(self) -> None:
        """State outside the vehicle's stream changed (executor, recording): the next
        ``latest()`` builds anew."""
        self._stale = True

    # ------------------------------------------------------------------ the producer
    def _make(self) -> Frame:
        state = self._build()
        self._seq += 1
        self.frames_built += 1
        frame = Frame(self._seq, time.monotonic(), state, state.model_dump_json())
        self._latest = frame
        self._stale = False
        return frame

    async def run(self) -> None:
        """Build and hand out frames until cancelled."""
        while True:
            await self._wait_next()
            now = time.monotonic()
            if self._fresh.is_set():
                self._fresh.clear()
                for group in self._groups.values():
                    group.schedule.unsent_fresh = True
            due = [g for g in self._groups.values() if g.schedule.due(now)]
            if not due:
                continue
            frame = self._make()
            for group in due:
                for slot in group.clients:
                    slot.offer(frame)
                group.schedule.taken(now)

    async def _wait_next(self) -> None:
        """Until fresh data arrives, a new client subscribes, or a schedule falls due."""
        now = time.monotonic()
        due_s = min((g.schedule.next_due_s() for g in self._groups.values()), default=None)
        timeout = None if due_s is None else max(0.0, due_s - now)
        if timeout == 0.0:
            return
        self._wake.clear()
        waits = {asyncio.ensure_future(e.wait()) for e in (self._fresh, self._wake)}
        try:
            await asyncio.wait(waits, timeout=timeout, return_when=asyncio.FIRST_COMPLETED)
        finally:
            # Cancelled, not awaited: a cancellation of run() arriving while it awaited their
            # end was swallowed with theirs, and run() went on for ever (shutdown hung).
            for w in waits:
                w.cancel()
