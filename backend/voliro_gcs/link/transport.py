"""MavlinkTransport: the ground station's one MAVLink connection (pymavlink) and its link state.

One receive thread reads the connection (select on its socket, then the frame decoder),
applies the vehicle's messages to the ``VehicleStateTracker``, hands them to the capability
that registered for their type (``on_vehicle_message``) and to the waiting requests
(``subscription``), hands every message (vehicle or not, decoded or not) to the listeners with
its monotonic receive time, sends our HEARTBEAT at 1 Hz and watches for silence. The asyncio
side never blocks: a request registers a subscription the receive thread feeds through
``loop.call_soon_threadsafe``.

Link state: ``waiting`` until the first vehicle HEARTBEAT (autopilot not INVALID, not a GCS),
``connected`` while the vehicle talks, ``lost`` after ``lost_after_s`` of silence (default 1.5 s,
so loss shows within 2 s), ``connected`` again ("back") on its next message, when the connect
hooks run again (the vehicle may have rebooted).

The capabilities (commands, parameters, setpoints, logs) are modules of their own on this
transport, as MAVSDK has one plugin per capability; ``link.MavlinkLink`` composes them.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import select
import socket
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass
from typing import Any, Self

from voliro_core.model import VehicleModel

from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.link.errors import LinkError, LinkTimeoutError
from voliro_gcs.state.models import LinkStateName
from voliro_gcs.state.tracker import VehicleStateTracker

log = logging.getLogger(__name__)

mavlink: Any = DIALECT

Listener = Callable[[Any, int], None]
LinkListener = Callable[[LinkStateName, LinkStateName], None]
VehicleHandler = Callable[[Any], None]
ConnectHook = Callable[[], Awaitable[None]]

MAV_AUTOPILOT_INVALID = 8
MAV_TYPE_GCS = 6
MAV_COMP_ID_MISSIONPLANNER = 190


@dataclass
class Subscription:
    """Messages matching ``predicate``, queued for one waiting request."""

    predicate: Callable[[Any], bool]
    loop: asyncio.AbstractEventLoop
    queue: asyncio.Queue[Any]


def mavutil_device(url: str) -> tuple[str, int]:
    """pymavlink device string and baud rate of a MAVLink URL.

    Accepts ``udpin://host:port``, ``udpout://host:port``, ``udp://host:port`` (listen, as
    MAVSDK), ``tcp://host:port``, ``tcpin://host:port``, ``serial:///dev/ttyX:baud`` and bare
    ``/dev/ttyX[:baud]``; also pymavlink's own ``udpin:host:port`` forms.
    """
    baud = 57600
    if url.startswith("serial://") or url.startswith("/dev/"):
        path = url.removeprefix("serial://")
        if ":" in path:
            path, baud_text = path.rsplit(":", 1)
            try:
                baud = int(baud_text)
            except ValueError as exc:
                raise ValueError(f"link {url!r}: baud rate {baud_text!r} is not a number") from exc
        return path, baud
    scheme, sep, rest = url.partition(":")
    if not sep or scheme not in ("udpin", "udpout", "udp", "tcp", "tcpin"):
        raise ValueError(
            f"link {url!r} is not a MAVLink URL such as udpin://127.0.0.1:14550, "
            "udpout://host:port, tcp://host:port or serial:///dev/ttyUSB0:57600"
        )
    rest = rest.removeprefix("//")
    host, _, port = rest.rpartition(":")
    if not port.isdigit():
        raise ValueError(f"link {url!r}: port {port!r} is not a number")
    if scheme == "udp":
        scheme = "udpin"
    return f"{scheme}:{host or '0.0.0.0'}:{port}", baud


class MavlinkTransport:
    """The MAVLink connection to one vehicle, its link state and its typed state.

    Construction does no I/O; ``await start()`` opens the connection and starts the receive
    thread, ``await stop()`` ends both. Listeners (``add_listener``) are called in the receive
    thread for every message, with ``time.monotonic_ns()`` of its arrival; they must be quick.
    """

    def __init__(
        self,
        url: str,
        model: VehicleModel | None = None,
        *,
        tracker: VehicleStateTracker | None = None,
        source_system: int = 255,
        source_component: int = MAV_COMP_ID_MISSIONPLANNER,
        lost_after_s: float = 1.5,
        heartbeat_period_s: float = 1.0,
        udp_rcvbuf_bytes: int = 4 * 1024 * 1024,
    ) -> None:
        self.url = url
        self._device, self._baud = mavutil_device(url)
        self.model = model or VehicleModel.default()
        self.state = tracker or VehicleStateTracker(self.model, url)
        self.state.link_url = url
        self.source_system = source_system
        self.source_component = source_component
        self.lost_after_s = lost_after_s
        self.heartbeat_period_s = heartbeat_period_s
        self.udp_rcvbuf_bytes = udp_rcvbuf_bytes
        self.target_system: int | None = None
        self.target_component: int = 1
        self.autopilot: int | None = None
        self.messages_received = 0
        self.bytes_received = 0
        # Our monotonic clock when the transport was made: setpoints are stamped from it.
        self.start_monotonic_s = time.monotonic()
        self._conn: Any = None
        self._mav: Any = None
        self._decode: Callable[[bytes], Any] = lambda data: None
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._send_lock = threading.Lock()
        self._listeners: list[Listener] = []
        self._link_listeners: list[LinkListener] = []
        self._vehicle_handlers: dict[str, VehicleHandler] = {}
        self._connect_hooks: list[ConnectHook] = []
        self._subs: list[Subscription] = []
        self._subs_lock = threading.Lock()
        self._loop: asyncio.AbstractEventLoop | None = None
        self._last_vehicle_rx_s: float | None = None
        self._bg_tasks: set[asyncio.Future[Any]] = set()
        self._connected_event: asyncio.Event | None = None

    # ------------------------------------------------------------------ lifecycle
    @property
    def link_state(self) -> LinkStateName:
        return self.state.link_state

    @property
    def running(self) -> bool:
        return self._running.is_set()

    async def start(self) -> None:
        """Open the connection and start receiving (idempotent)."""
        if self.running:
            return
        self._loop = asyncio.get_running_loop()
        self._connected_event = asyncio.Event()
        self._conn = await asyncio.to_thread(self._open)
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="mavlink-rx", daemon=True)
        self._thread.start()

    def _open(self) -> Any:
        from pymavlink import mavutil

        conn = mavutil.mavlink_connection(
            self._device,
            baud=self._baud,
            source_system=self.source_system,
            source_component=self.source_component,
            autoreconnect=True,
        )
        conn.mav = make_mav(conn, self.source_system, self.source_component)
        port = getattr(conn, "port", None)
        if isinstance(port, socket.socket) and port.type == socket.SOCK_DGRAM:
            # Bursts at 5,000 msg/s must not overflow the kernel buffer between two reads.
            with contextlib.suppress(OSError):
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, self.udp_rcvbuf_bytes)
        self._mav = conn.mav
        # Whole frames per datagram only on UDP; byte streams (serial, TCP) keep pymavlink's
        # resynchronising parser.
        is_udp = isinstance(port, socket.socket) and port.type == socket.SOCK_DGRAM
        self._decode = FrameDecoder(conn.mav).decode if is_udp else conn.mav.parse_buffer
        return conn

    async def stop(self) -> None:
        """Stop the receive thread and close the connection."""
        if not self.running:
            return
        self._running.clear()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 2.0)
        for task in list(self._bg_tasks):
            task.cancel()
        with contextlib.suppress(Exception):
            self._conn.close()
        self._set_link_state("waiting" if self.target_system is None else "lost")

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def add_listener(self, callback: Listener) -> None:
        """``callback(msg, log_time_ns)`` for every message received, in the receive thread."""
        self._listeners.append(callback)

    def remove_listener(self, callback: Listener) -> None:
        with contextlib.suppress(ValueError):
            self._listeners.remove(callback)

    def add_link_listener(self, callback: LinkListener) -> None:
        """``callback(old_state, new_state)`` on every link-state change (receive thread)."""
        self._link_listeners.append(callback)

    def on_vehicle_message(self, mtype: str, handler: VehicleHandler) -> None:
        """``handler(msg)`` for each vehicle message of type ``mtype`` (receive thread), after
        the state applied it and before the waiting requests see it; one handler per type."""
        if mtype in self._vehicle_handlers:
            raise ValueError(f"{mtype} already has a handler on the link")
        self._vehicle_handlers[mtype] = handler

    def add_connect_hook(self, hook: ConnectHook) -> None:
        """``await hook()`` in the event loop on every (re)connection; cancelled by ``stop``."""
        self._connect_hooks.append(hook)

    async def wait_connected(self, timeout_s: float = 10.0) -> None:
        """Wait until the vehicle's heartbeat has been seen; LinkTimeout otherwise."""
        if self._connected_event is None:
            raise LinkError("link not started")
        try:
            await asyncio.wait_for(self._connected_event.wait(), timeout_s)
        except TimeoutError as exc:
            raise LinkTimeoutError(
                f"no vehicle heartbeat on {self.url} within {timeout_s:g} s"
            ) from exc

    # ------------------------------------------------------------------ receive thread
    def _run(self) -> None:
        conn = self._conn
        fd = getattr(conn, "fd", None)
        next_heartbeat_s = 0.0
        while self._running.is_set():
            now_s = time.monotonic()
            if now_s >= next_heartbeat_s:
                self._send_heartbeat()
                next_heartbeat_s = now_s + self.heartbeat_period_s
            self._check_silence(now_s)
            try:
                if fd is not None:
                    ready, _, _ = select.select([fd], [], [], 0.05)
                    if not ready:
                        continue
                self._read_available(conn)
                if fd is None:
                    time.sleep(0.002)
            except (OSError, ValueError) as exc:
                if not self._running.is_set():
                    break
                log.warning("MAVLink read error on %s: %s", self.url, exc)
                time.sleep(0.1)

    def _read_available(self, conn: Any) -> None:
        # Drain what is there: several datagrams per wake-up at high rates.
        for _ in range(256):
            data = conn.recv(65535)
            if not data:
                return
            self.bytes_received += len(data)
            msgs = self._decode(data)
            if msgs:
                now_ns = time.monotonic_ns()
                for msg in msgs:
                    self._handle(msg, now_ns)

    def _handle(self, msg: Any, now_ns: int) -> None:
        self.messages_received += 1
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        src = msg.get_srcSystem()
        if (
            self.target_system is None
            and mtype == "HEARTBEAT"
            and msg.autopilot != MAV_AUTOPILOT_INVALID
            and msg.type != MAV_TYPE_GCS
        ):
            self.target_system = src
            self.target_component = msg.get_srcComponent()
            self.autopilot = msg.autopilot
        if src == self.target_system and self.target_system is not None:
            self._last_vehicle_rx_s = now_ns * 1e-9
            if mtype == "HEARTBEAT":
                self.state.last_heartbeat_monotonic_s = self._last_vehicle_rx_s
            if self.state.link_state != "connected" and (
                mtype == "HEARTBEAT" or self.state.link_state == "lost"
            ):
                self._on_connected()
            self.state.apply(msg)
            handler = self._vehicle_handlers.get(mtype)
            if handler is not None:
                handler(msg)
            with self._subs_lock:
                subs = list(self._subs)
            for sub in subs:
                if sub.predicate(msg):
                    sub.loop.call_soon_threadsafe(sub.queue.put_nowait, msg)
        for listener in self._listeners:
            try:
                listener(msg, now_ns)
            except Exception:
                log.exception("MAVLink listener %r failed", listener)

    def _check_silence(self, now_s: float) -> None:
        last = self._last_vehicle_rx_s
        if (
            self.state.link_state == "connected"
            and last is not None
            and now_s - last > self.lost_after_s
        ):
            log.warning("link %s lost: no message for %.1f s", self.url, now_s - last)
            self._set_link_state("lost")

    def _on_connected(self) -> None:
        back = self.state.link_state == "lost"
        self._set_link_state("connected")
        log.info(
            "link %s %s (system %s)", self.url, "back" if back else "connected", self.target_system
        )
        loop = self._loop
        if loop is not None and not loop.is_closed():
            loop.call_soon_threadsafe(self._on_connected_async)

    def _on_connected_async(self) -> None:
        if self._connected_event is not None:
            self._connected_event.set()
        for hook in self._connect_hooks:
            task = asyncio.ensure_future(hook())
            self._bg_tasks.add(task)
            task.add_done_callback(self._bg_tasks.discard)

    def _set_link_state(self, new: LinkStateName) -> None:
        old = self.state.link_state
        if old == new:
            return
        self.state.link_state = new
        for cb in list(self._link_listeners):
            try:
                cb(old, new)
            except Exception:
                log.exception("link listener %r failed", cb)

    # ------------------------------------------------------------------ sending
    def send(self, msg: Any) -> None:
        """Send one message object of the dialect (thread-safe)."""
        if self._mav is None:
            raise LinkError("link not started")
        with self._send_lock:
            self._mav.send(msg)

    def send_together(self, msgs: list[Any]) -> None:
        """Send messages in one write (one UDP datagram), so they leave and arrive together:
        a thread preempted between two sends would otherwise split them by its wait."""
        if self._mav is None:
            raise LinkError("link not started")
        with self._send_lock:
            mav = self._mav
            buf = bytearray()
            for msg in msgs:
                buf += msg.pack(mav)
                mav.seq = (mav.seq + 1) % 256
            mav.file.write(bytes(buf))
            mav.total_packets_sent += len(msgs)
            mav.total_bytes_sent += len(buf)

    def _send_heartbeat(self) -> None:
        with contextlib.suppress(OSError, AttributeError, TypeError):
            self.send(
                mavlink.MAVLink_heartbeat_message(MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID, 0, 0, 4, 3)
            )

    # ------------------------------------------------------------------ requests
    def target(self) -> tuple[int, int]:
        """The vehicle's (system, component); LinkError before its first heartbeat."""
        if self.target_system is None:
            raise LinkError(f"no vehicle seen on {self.url} yet")
        return self.target_system, self.target_component

    @contextlib.contextmanager
    def subscription(self, predicate: Callable[[Any], bool]) -> Iterator[Subscription]:
        """Queue the vehicle's messages matching ``predicate`` while the block runs (in the
        event loop): subscribe before sending the request, so no answer is missed."""
        sub = Subscription(predicate, asyncio.get_running_loop(), asyncio.Queue())
        with self._subs_lock:
            self._subs.append(sub)
        try:
            yield sub
        finally:
            with self._subs_lock, contextlib.suppress(ValueError):
                self._subs.remove(sub)

    @staticmethod
    async def next_message(sub: Subscription, deadline_s: float) -> Any | None:
        """The subscription's next message, or None at the monotonic ``deadline_s``."""
        remaining = deadline_s - time.monotonic()
        if remaining <= 0:
            return None
        try:
            return await asyncio.wait_for(sub.queue.get(), remaining)
        except TimeoutError:
            return None
