"""MavlinkTransport: the ground station's one MAVLink connection, its link state and its vehicle.

One receive thread reads the port (``link.sockets``: UDP, TCP or serial; select on it, then
the frame decoder), counts every sender in the component table (``link.components``), applies
the pinned vehicle's messages to the ``VehicleStateTracker``, hands them to the capability
that registered for their type (``on_vehicle_message``) and to the waiting requests
(``subscription``), hands every message (vehicle or not, decoded or not) to the listeners with
its monotonic receive time, sends our HEARTBEAT at 1 Hz and watches for silence. The asyncio
side never blocks: a request registers a subscription the receive thread feeds through
``loop.call_soon_threadsafe``.

Trust (docs/operations.md "Security model"): the vehicle is the (system id, component id,
source address) of the first autopilot HEARTBEAT (autopilot not INVALID, not a GCS, and
``vehicle_system_id`` when set); only its messages drive the state, answer requests and count
as link activity, and on UDP we send only to its address (nothing before it is known) plus a
copy of its messages to each ``forward`` output. It is chosen again only while the link is
``lost``. With ``signing_key`` every frame we send is signed and unsigned or wrongly signed
frames are refused (counted in ``signing_counters``).

Link state: ``waiting`` until the first vehicle HEARTBEAT, ``connected`` while the vehicle
talks, ``lost`` after ``lost_after_s`` of silence (default 1.5 s, so loss shows within 2 s),
``connected`` again ("back") on its next message, when the connect hooks run again (the
vehicle may have rebooted).

The capabilities (commands, parameters, setpoints, logs) are modules of their own on this
transport, as MAVSDK has one plugin per capability; ``link.MavlinkLink`` composes them.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import select
import threading
import time
from collections.abc import Awaitable, Callable, Iterator
from dataclasses import dataclass
from typing import Any, Self

from voliro_core.mavlink.signing import SigningCounters, enable_signing
from voliro_core.model import VehicleModel

from voliro_gcs.link.components import (
    MAV_AUTOPILOT_INVALID,
    MAV_TYPE_GCS,
    Component,
    ComponentKey,
    ComponentTable,
    is_autopilot_heartbeat,
)
from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.link.errors import LinkError, LinkTimeoutError
from voliro_gcs.link.sockets import (
    Address,
    LinkUrl,
    Port,
    UdpPort,
    forward_address,
    open_port,
    parse_link_url,
    resolve,
)
from voliro_gcs.state.models import LinkStateName
from voliro_gcs.state.tracker import VehicleStateTracker

log = logging.getLogger(__name__)

mavlink: Any = DIALECT

Listener = Callable[[Any, int], None]
LinkListener = Callable[[LinkStateName, LinkStateName], None]
VehicleHandler = Callable[[Any], None]
ConnectHook = Callable[[], Awaitable[None]]

MAV_COMP_ID_MISSIONPLANNER = 190
# reads of what waits in the socket before a silence counts as a lost link (a flood of others'
# datagrams ahead of the vehicle's is read this many batches deep)
SILENCE_DRAIN_BATCHES = 8


@dataclass
class Subscription:
    """Messages matching ``predicate``, queued for one waiting request."""

    predicate: Callable[[Any], bool]
    loop: asyncio.AbstractEventLoop
    queue: asyncio.Queue[Any]


class MavlinkTransport:
    """The MAVLink connection to one vehicle, its link state and its typed state.

    Construction does no I/O; ``await start()`` opens the connection and starts the receive
    thread, ``await stop()`` ends both. Listeners (``add_listener``) are called in the receive
    thread for every message from every sender, with ``time.monotonic_ns()`` of its arrival;
    they must be quick (``from_vehicle(msg)`` tells the vehicle's apart).

    ``vehicle_system_id``: accept only this system as the vehicle (None: the first
    autopilot). ``forward``: ``udpout://host:port`` outputs that get a copy of every vehicle
    message (QGroundControl beside us). ``signing_key``: the 32-byte MAVLink 2 signing
    secret (``voliro_core.mavlink.signing.parse_signing_key``), None for no signing.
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
        vehicle_system_id: int | None = None,
        forward: tuple[str, ...] | list[str] = (),
        signing_key: bytes | None = None,
    ) -> None:
        self.url = url
        self._url: LinkUrl = parse_link_url(url)
        self.model = model or VehicleModel.default()
        self.state = tracker or VehicleStateTracker(self.model, url)
        self.state.link_url = url
        self.source_system = source_system
        self.source_component = source_component
        self.lost_after_s = lost_after_s
        self.heartbeat_period_s = heartbeat_period_s
        self.udp_rcvbuf_bytes = udp_rcvbuf_bytes
        if vehicle_system_id is not None and not 1 <= vehicle_system_id <= 255:
            raise ValueError(f"vehicle_system_id must be 1..255, got {vehicle_system_id}")
        self.vehicle_system_id = vehicle_system_id
        self.forward: tuple[Address, ...] = tuple(forward_address(f) for f in forward)
        self.target_system: int | None = None
        self.target_component: int = 1
        self.autopilot: int | None = None
        self.messages_received = 0
        self.bytes_received = 0
        self.components = ComponentTable()
        # Our monotonic clock when the transport was made: setpoints are stamped from it.
        self.start_monotonic_s = time.monotonic()
        self._port: Port | None = None
        self._remote: Address | None = None
        self._next_resolve_s = 0.0
        self._forward_to: tuple[Address, ...] = ()
        self._forward_port: UdpPort | None = None
        self._vehicle: ComponentKey | None = None
        self._mav: Any = make_mav(None, source_system, source_component)
        self.signing_enabled = signing_key is not None
        self.signing_key = signing_key  # the setpoint stream process signs with it too
        self.signing_counters: SigningCounters | None = (
            enable_signing(self._mav, signing_key) if signing_key is not None else None
        )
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

    @property
    def vehicle_address(self) -> Address | None:
        """The source address of the pinned vehicle, None before one is pinned."""
        return self._vehicle[2] if self._vehicle is not None else None

    async def start(self) -> None:
        """Open the connection and start receiving (idempotent)."""
        if self.running:
            return
        self._loop = asyncio.get_running_loop()
        self._connected_event = asyncio.Event()
        self._port = await asyncio.to_thread(self._open)
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="mavlink-rx", daemon=True)
        self._thread.start()

    def _open(self) -> Port:
        # Names resolved once (a lookup per send would stall the setpoint stream on DNS).
        self._resolve_remote()
        self._forward_to = tuple(resolve(*a) for a in self.forward)
        port = open_port(self._url, udp_rcvbuf_bytes=self.udp_rcvbuf_bytes)
        if self.forward:
            self._forward_port = UdpPort(("0.0.0.0", 0), 256 * 1024)
        # Whole frames per datagram only on UDP; byte streams (serial, TCP) keep pymavlink's
        # resynchronising parser.
        udp = self._url.is_udp
        self._decode = FrameDecoder(self._mav).decode if udp else self._mav.parse_buffer
        return port

    async def stop(self) -> None:
        """Stop the receive thread and close the connection."""
        if not self.running:
            return
        self._running.clear()
        if self._thread is not None:
            await asyncio.to_thread(self._thread.join, 2.0)
        for task in list(self._bg_tasks):
            task.cancel()
        ports, self._port, self._forward_port = (self._port, self._forward_port), None, None
        for port in ports:
            if port is not None:
                with contextlib.suppress(OSError):
                    port.close()
        self._set_link_state("waiting" if self.target_system is None else "lost")

    async def __aenter__(self) -> Self:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    def add_listener(self, callback: Listener) -> None:
        """``callback(msg, log_time_ns)`` for every message received from any sender, in the
        receive thread (raw traffic of other components too: the recorder keeps it)."""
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

    def from_vehicle(self, msg: Any) -> bool:
        """Whether a message handed to the listeners came from the pinned vehicle."""
        return bool(getattr(msg, "_from_vehicle", False))

    def component_list(self) -> list[tuple[Component, bool]]:
        """The components on the link, most recently heard first, each with "is the vehicle"."""
        pinned = self._vehicle
        return [(c, c.key == pinned) for c in self.components.snapshot()]

    # ------------------------------------------------------------------ receive thread
    def _run(self) -> None:
        next_heartbeat_s = 0.0
        while self._running.is_set():
            now_s = time.monotonic()
            if now_s >= next_heartbeat_s:
                self._send_heartbeat()
                next_heartbeat_s = now_s + self.heartbeat_period_s
            port = self._port
            try:
                fd = port.fileno() if port is not None else None
                if port is None or fd is None:
                    time.sleep(0.05)  # TCP reconnecting
                else:
                    ready, _, _ = select.select([fd], [], [], 0.05)
                    if ready:
                        self._read_available(port)
            except (OSError, ValueError) as exc:
                if not self._running.is_set():
                    break
                log.warning("MAVLink read error on %s: %s", self.url, exc)
                time.sleep(0.1)
            self._check_silence(port)

    def _read_available(self, port: Port) -> int:
        """Read and handle what the port has; the number of datagrams (or reads) it gave."""
        received = port.receive()
        for data, address in received:
            self.bytes_received += len(data)
            msgs = self._decode(data)
            if msgs:
                now_ns = time.monotonic_ns()
                forwarded = bytearray()
                for msg in msgs:
                    if self._handle(msg, address, now_ns) and self.forward:
                        forwarded += msg.get_msgbuf()
                if forwarded:
                    self._forward(bytes(forwarded))
        return len(received)

    def _handle(self, msg: Any, address: Address, now_ns: int) -> bool:
        """Apply one message; True when it came from the vehicle."""
        self.messages_received += 1
        mtype = msg.get_type()
        from_vehicle = False
        if mtype != "BAD_DATA":
            now_s = now_ns * 1e-9
            entry = self.components.heard(msg, address, now_s)
            key = entry.key
            if (
                key != self._vehicle
                and self.state.link_state != "connected"
                and is_autopilot_heartbeat(msg, self.vehicle_system_id)
            ):
                self._pin(key, msg)
            from_vehicle = key == self._vehicle
            if from_vehicle:
                self._on_vehicle_message(msg, mtype, now_s)
        msg._from_vehicle = from_vehicle
        for listener in self._listeners:
            try:
                listener(msg, now_ns)
            except Exception:
                log.exception("MAVLink listener %r failed", listener)
        return from_vehicle

    def _pin(self, key: ComponentKey, msg: Any) -> None:
        """Make ``key`` the vehicle (only while the link is not connected: waiting or lost)."""
        if self._vehicle is not None:
            log.warning(
                "link %s: vehicle re-selected after loss: system %s component %s at %s:%s",
                self.url, key[0], key[1], *key[2],
            )  # fmt: skip
            self.state.replace_vehicle()  # a different vehicle (or a restarted one)
        self._vehicle = key
        self.components.pin(key)
        self.target_system, self.target_component = key[0], key[1]
        self.autopilot = msg.autopilot

    def _on_vehicle_message(self, msg: Any, mtype: str, now_s: float) -> None:
        self._last_vehicle_rx_s = now_s
        if mtype == "HEARTBEAT":
            self.state.last_heartbeat_monotonic_s = now_s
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

    def _silent_for_s(self) -> float | None:
        last = self._last_vehicle_rx_s
        if self.state.link_state != "connected" or last is None:
            return None
        silence_s = time.monotonic() - last
        return silence_s if silence_s > self.lost_after_s else None

    def _check_silence(self, port: Port | None) -> None:
        if self._silent_for_s() is None:
            return
        # Drain the socket before judging: when this thread was starved (a loaded machine, a
        # long GIL hold, a slow listener), what the vehicle sent meanwhile waits there, and
        # the vehicle was not silent.
        if port is not None:
            with contextlib.suppress(OSError, ValueError):
                for _ in range(SILENCE_DRAIN_BATCHES):
                    if not self._read_available(port):
                        break
        silence_s = self._silent_for_s()
        if silence_s is not None:
            log.warning("link %s lost: no message for %.1f s", self.url, silence_s)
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
    def _destination(self) -> Address | None:
        """Where our messages go: the vehicle (udpin: once pinned), the remote (udpout), the
        one peer of a byte stream."""
        if self._url.scheme == "udpin":
            return self.vehicle_address
        if self._remote is None and time.monotonic() >= self._next_resolve_s:
            self._resolve_remote()
        return self._remote  # udpout's remote; byte streams ignore it

    def _resolve_remote(self) -> None:
        """udpout's remote address; a name not known yet (a container starting) is tried
        again at most once a second, from the sender's thread."""
        if self._url.scheme != "udpout":
            return
        self._next_resolve_s = time.monotonic() + 1.0
        try:
            self._remote = resolve(self._url.host, self._url.port)
        except OSError as exc:
            log.warning("link %s: %s; trying again", self.url, exc)

    def destination(self) -> Address | None:
        """Where our messages go now (None: nowhere yet, or a byte stream's one peer)."""
        return self._destination() if self._url.is_udp else None

    def udp_socket(self) -> Any:
        """The UDP socket we send from (None on TCP and serial, or before ``start``): the
        setpoint stream process sends from it too, so the vehicle sees one source address."""
        port = self._port
        return port.sock if isinstance(port, UdpPort) else None

    def _write(self, buf: bytes) -> None:
        port = self._port
        if port is None:
            raise LinkError("link not started")
        to = self._destination()
        if to is None and self._url.is_udp:
            return
        try:
            port.send(buf, to)
        except OSError as exc:
            if not self.running:  # closed by stop() under a sender's feet
                raise LinkError(f"link {self.url} stopped") from exc
            raise

    def _forward(self, buf: bytes) -> None:
        port = self._forward_port
        if port is not None:
            for address in self._forward_to:
                port.send(buf, address)

    def send(self, msg: Any) -> None:
        """Send one message object of the dialect to the vehicle (thread-safe)."""
        self.send_together([msg])

    def send_together(self, msgs: list[Any]) -> None:
        """Send messages in one write (one UDP datagram), so they leave and arrive together:
        a thread preempted between two sends would otherwise split them by its wait."""
        if self._port is None:
            raise LinkError("link not started")
        with self._send_lock:
            mav = self._mav
            buf = bytearray()
            for msg in msgs:
                buf += msg.pack(mav)
                mav.seq = (mav.seq + 1) % 256
            self._write(bytes(buf))
            mav.total_packets_sent += len(msgs)
            mav.total_bytes_sent += len(buf)

    def _send_heartbeat(self) -> None:
        with contextlib.suppress(OSError, LinkError):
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
