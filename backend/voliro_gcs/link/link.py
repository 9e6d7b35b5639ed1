"""MavlinkLink: the ground station's one MAVLink connection (pymavlink).

One receive thread reads the connection (select on its socket, then pymavlink's
``parse_buffer``), applies the vehicle's messages to the ``VehicleStateTracker``, hands every
message (vehicle or not, decoded or not) to the listeners with its monotonic receive time,
sends our HEARTBEAT at 1 Hz and watches for silence. The asyncio side never blocks: requests
(commands, parameters, log list) register a subscription the receive thread feeds through
``loop.call_soon_threadsafe``; log data is collected in the thread and polled.

Link state: ``waiting`` until the first vehicle HEARTBEAT (autopilot not INVALID, not a GCS),
``connected`` while the vehicle talks, ``lost`` after ``lost_after_s`` of silence (default 1.5 s,
so loss shows within 2 s), ``connected`` again ("back") on its next message, when the streams
are requested again (the vehicle may have rebooted).

Why pymavlink rather than MAVSDK here: the recorder needs every raw message as received, the
state needs DEBUG_FLOAT_ARRAY ("TILT", "WRENCH") and ESC_STATUS that MAVSDK's plugins do not
expose, the log download needs per-chunk progress and retries, and everything shares one
connection (MAVSDK would open its own). MAVSDK is the independent client in the tests.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import os
import select
import socket
import struct
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voliro_core.mavlink import frames, px4
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    decode_param_value,
    encode_param_value,
)
from voliro_core.mavlink.px4 import LOG_DATA_CHUNK_BYTES
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint

from voliro_gcs.link.decoder import FrameDecoder
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.state.models import LinkStateName
from voliro_gcs.state.tracker import VehicleStateTracker

log = logging.getLogger(__name__)

mavlink: Any = DIALECT

Listener = Callable[[Any, int], None]
LinkListener = Callable[[LinkStateName, LinkStateName], None]

MAV_AUTOPILOT_INVALID = 8
MAV_AUTOPILOT_ARDUPILOTMEGA = 3
MAV_TYPE_GCS = 6
MAV_COMP_ID_MISSIONPLANNER = 190
MAV_RESULT_ACCEPTED = 0
MAV_RESULT_IN_PROGRESS = 5
MAV_PARAM_TYPE_REAL32 = 9
MAV_FRAME_LOCAL_NED = 1
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED = 1
# SET_POSITION_TARGET_LOCAL_NED: use position, velocity, acceleration; the attitude comes from
# SET_ATTITUDE_TARGET, so yaw and yaw rate are ignored here.
POSITION_TARGET_TYPEMASK_YAW_IGNORES = 1024 | 2048
ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE = 64
MAVLINK_MSG_ID_HOME_POSITION = 242
# How long takeoff() waits for HOME_POSITION (asked for with REQUEST_MESSAGE) before refusing:
# PX4 reads NAV_TAKEOFF param7 as AMSL, so without the home altitude there is no correct value.
HOME_WAIT_S = 2.0

# Streams the state, the recorder and the 3D view need, with their rates (Hz).
DEFAULT_STREAM_RATES_HZ: dict[str, float] = {
    "ATTITUDE_QUATERNION": 50.0,
    "LOCAL_POSITION_NED": 50.0,
    "POSITION_TARGET_LOCAL_NED": 50.0,
    "ATTITUDE_TARGET": 50.0,
    "ACTUATOR_OUTPUT_STATUS": 50.0,
    # The interval applies to the whole stream (PX4, docs/mavlink.md): each period sends the
    # TILT and WRENCH arrays, and all three ESC_STATUS batches of 4 ESCs.
    "DEBUG_FLOAT_ARRAY": 50.0,
    "ESC_STATUS": 50.0,
    "BATTERY_STATUS": 5.0,
    "SYS_STATUS": 2.0,
    "EXTENDED_SYS_STATE": 2.0,
    "ESC_INFO": 1.0,
    "HOME_POSITION": 1.0,
    # Simulation-only ground truth (PX4 SITL / voliro-sim; a real vehicle has none): the
    # report scores the attitude against it when recorded (docs/mavlink.md). At the
    # estimate's rate so both give the statistic the same number of samples.
    "HIL_STATE_QUATERNION": 50.0,
}
TILT_SERVO_PARAMS = tuple(f"CA_SV_TL{n}_{end}" for n in range(6) for end in ("MINA", "MAXA"))


class LinkError(RuntimeError):
    """The link is not running, the vehicle is unknown or did not answer."""


class LinkTimeoutError(LinkError):
    """No answer from the vehicle within the timeout, after all retries."""


class ParamError(LinkError):
    """A parameter is unknown to the vehicle or it refused the new value."""


@dataclass(frozen=True)
class CommandAck:
    """The vehicle's answer to a COMMAND_LONG."""

    command: int
    result: int
    result_name: str
    reason: str = ""  # the vehicle's STATUSTEXT around the ACK, if any

    @property
    def accepted(self) -> bool:
        return self.result == MAV_RESULT_ACCEPTED


@dataclass(frozen=True)
class ParamValue:
    name: str
    value: float | int
    type: str  # "float" | "int32" (docs/api.md)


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


@dataclass
class _Subscription:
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


class MavlinkLink:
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
        stream_rates_hz: dict[str, float] | None = None,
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
        self.stream_rates_hz = dict(
            DEFAULT_STREAM_RATES_HZ if stream_rates_hz is None else stream_rates_hz
        )
        self.udp_rcvbuf_bytes = udp_rcvbuf_bytes
        self.target_system: int | None = None
        self.target_component: int = 1
        self.autopilot: int | None = None
        self.messages_received = 0
        self.bytes_received = 0
        self._conn: Any = None
        self._mav: Any = None
        self._decode: Callable[[bytes], Any] = lambda data: None
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._send_lock = threading.Lock()
        self._listeners: list[Listener] = []
        self._link_listeners: list[LinkListener] = []
        self._subs: list[_Subscription] = []
        self._subs_lock = threading.Lock()
        self._downloads: dict[int, LogDownload] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._last_vehicle_rx_s: float | None = None
        self._start_monotonic_s = time.monotonic()
        self._param_types: dict[str, int] = {}
        self._bg_tasks: set[asyncio.Future[Any]] = set()
        self._connected_event: asyncio.Event | None = None
        self.home_amsl_m: float | None = None  # HOME_POSITION altitude, for PX4's AMSL take-off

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

    async def __aenter__(self) -> MavlinkLink:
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
            if mtype == "LOG_DATA":
                self._on_log_data(msg)
            elif mtype == "HOME_POSITION":
                self.home_amsl_m = msg.altitude / 1000.0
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
        task = asyncio.ensure_future(self._after_connect())
        self._bg_tasks.add(task)
        task.add_done_callback(self._bg_tasks.discard)

    async def _after_connect(self) -> None:
        """Request the streams we need, and the tilt-servo ranges the PX4 path uses."""
        try:
            # The home altitude first: a take-off needs it (AMSL), and the HOME_POSITION
            # stream may be slow (PX4 and the simulator send it at 0.5..1 Hz).
            with contextlib.suppress(LinkError):
                await self.request_message(MAVLINK_MSG_ID_HOME_POSITION)
            await self.request_streams()
            for name in TILT_SERVO_PARAMS:
                with contextlib.suppress(LinkError):
                    await self.param_get(name, timeout_s=0.3, retries=1)
        except asyncio.CancelledError:
            raise
        except Exception:
            log.exception("requesting streams from %s failed", self.url)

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

    def _target(self) -> tuple[int, int]:
        if self.target_system is None:
            raise LinkError(f"no vehicle seen on {self.url} yet")
        return self.target_system, self.target_component

    def _subscribe(self, predicate: Callable[[Any], bool]) -> _Subscription:
        loop = asyncio.get_running_loop()
        sub = _Subscription(predicate, loop, asyncio.Queue())
        with self._subs_lock:
            self._subs.append(sub)
        return sub

    def _unsubscribe(self, sub: _Subscription) -> None:
        with self._subs_lock, contextlib.suppress(ValueError):
            self._subs.remove(sub)

    @staticmethod
    async def _next(sub: _Subscription, deadline_s: float) -> Any | None:
        remaining = deadline_s - time.monotonic()
        if remaining <= 0:
            return None
        try:
            return await asyncio.wait_for(sub.queue.get(), remaining)
        except TimeoutError:
            return None

    # ------------------------------------------------------------------ commands
    async def command_long(
        self,
        command: int,
        params: Sequence[float] = (),
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
        in_progress_timeout_s: float = 10.0,
    ) -> CommandAck:
        """Send COMMAND_LONG and wait for its COMMAND_ACK (retrying with confirmation + 1).

        The result carries the vehicle's STATUSTEXT reason (PX4 explains refusals that way).
        """
        sysid, compid = self._target()
        p = [float(x) for x in params] + [0.0] * (7 - len(params))
        sub = self._subscribe(
            lambda m: (
                (m.get_type() == "COMMAND_ACK" and m.command == command)
                or m.get_type() == "STATUSTEXT"
            )
        )
        texts: list[str] = []
        try:
            for attempt in range(retries + 1):
                self.send(
                    mavlink.MAVLink_command_long_message(sysid, compid, command, attempt, *p[:7])
                )
                deadline = time.monotonic() + timeout_s
                while (m := await self._next(sub, deadline)) is not None:
                    if m.get_type() == "STATUSTEXT":
                        texts.append(str(m.text))
                        continue
                    if m.result == MAV_RESULT_IN_PROGRESS:
                        deadline = time.monotonic() + in_progress_timeout_s
                        continue
                    if m.result != MAV_RESULT_ACCEPTED and not texts:
                        # PX4 may send the reason just after the ACK.
                        late = await self._next(sub, time.monotonic() + 0.2)
                        if late is not None and late.get_type() == "STATUSTEXT":
                            texts.append(str(late.text))
                    return CommandAck(
                        command, int(m.result), _enum_name("MAV_RESULT", m.result), "; ".join(texts)
                    )
        finally:
            self._unsubscribe(sub)
        raise LinkTimeoutError(
            f"no COMMAND_ACK for {_enum_name('MAV_CMD', command)} after {retries + 1} attempts"
        )

    async def arm(self) -> CommandAck:
        return await self.command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, [1.0])

    async def disarm(self, force: bool = False) -> CommandAck:
        return await self.command_long(
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM,
            [0.0, float(px4.FORCE_ARM_DISARM_MAGIC) if force else 0.0],
        )

    async def request_message(self, msg_id: int) -> CommandAck:
        """MAV_CMD_REQUEST_MESSAGE: the vehicle sends message ``msg_id`` once."""
        return await self.command_long(
            mavlink.MAV_CMD_REQUEST_MESSAGE, [float(msg_id)], timeout_s=0.5, retries=2
        )

    async def home_altitude_amsl_m(self, timeout_s: float = HOME_WAIT_S) -> float | None:
        """The home altitude AMSL from HOME_POSITION; if not seen yet, asks for it
        (REQUEST_MESSAGE 242) and waits up to ``timeout_s``. None if it does not come."""
        if self.home_amsl_m is not None:
            return self.home_amsl_m
        sub = self._subscribe(lambda m: m.get_type() == "HOME_POSITION")
        try:
            deadline = time.monotonic() + timeout_s
            with contextlib.suppress(LinkError):
                ack = await self.request_message(MAVLINK_MSG_ID_HOME_POSITION)
                if not ack.accepted:  # not on request: the stream may still bring it
                    log.info("vehicle refused REQUEST_MESSAGE HOME_POSITION (%s)", ack.result_name)
            while self.home_amsl_m is None and await self._next(sub, deadline) is not None:
                pass
        finally:
            self._unsubscribe(sub)
        return self.home_amsl_m

    async def takeoff(self, altitude_m: float | None = None) -> CommandAck:
        """MAV_CMD_NAV_TAKEOFF; ``altitude_m`` above the take-off point (None: the vehicle's
        default, MIS_TAKEOFF_ALT). PX4 reads param7 of COMMAND_LONG as AMSL (the simulator
        too), so the home altitude is added; without HOME_POSITION (asked for and awaited
        briefly) LinkError: a relative altitude sent as AMSL would be refused ("altitude
        -487 m") or, worse, taken."""
        alt = math.nan
        if altitude_m is not None:
            home_amsl_m = await self.home_altitude_amsl_m()
            if home_amsl_m is None:
                raise LinkError(
                    "take-off altitude not sent: the vehicle reported no home position "
                    f"(HOME_POSITION) within {HOME_WAIT_S:g} s, and PX4 takes the altitude as "
                    "AMSL; take off without altitude_m to use the vehicle's MIS_TAKEOFF_ALT"
                )
            alt = altitude_m + home_amsl_m
        nan = math.nan
        return await self.command_long(
            mavlink.MAV_CMD_NAV_TAKEOFF, [nan, 0.0, 0.0, nan, nan, nan, alt]
        )

    async def land(self) -> CommandAck:
        nan = math.nan
        return await self.command_long(
            mavlink.MAV_CMD_NAV_LAND, [0.0, 0.0, 0.0, nan, nan, nan, nan]
        )

    async def set_mode(self, mode: str) -> CommandAck:
        """PX4 mode by name (HOLD, OFFBOARD, LAND, TAKEOFF, MISSION, POSCTL, ...)."""
        main, sub = px4.mode_of_name(mode)
        return await self.command_long(
            mavlink.MAV_CMD_DO_SET_MODE,
            [float(MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), float(main), float(sub)],
        )

    async def hold(self) -> CommandAck:
        return await self.set_mode("HOLD")

    async def set_message_interval(self, message: str | int, rate_hz: float) -> CommandAck:
        """MAV_CMD_SET_MESSAGE_INTERVAL; rate 0 stops the stream."""
        msg_id = (
            message if isinstance(message, int) else getattr(mavlink, f"MAVLINK_MSG_ID_{message}")
        )
        interval_us = -1.0 if rate_hz <= 0 else 1e6 / rate_hz
        return await self.command_long(
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL,
            [float(msg_id), interval_us],
            timeout_s=0.5,
            retries=2,
        )

    async def request_streams(self) -> dict[str, CommandAck | None]:
        """Ask for every stream in ``stream_rates_hz`` at its rate; None where no ACK came."""
        results: dict[str, CommandAck | None] = {}
        for name, rate in self.stream_rates_hz.items():
            try:
                results[name] = await self.set_message_interval(name, rate)
            except LinkTimeoutError:
                results[name] = None
            if results[name] is not None and not results[name].accepted:  # type: ignore[union-attr]
                log.info("vehicle refused stream %s at %g Hz", name, rate)
        return results

    # ------------------------------------------------------------------ setpoints
    def send_setpoint_6dof(self, setpoint: Setpoint, sampled_at_s: float | None = None) -> None:
        """One 6-DOF offboard setpoint: SET_POSITION_TARGET_LOCAL_NED (position, velocity,
        acceleration, NED) + SET_ATTITUDE_TARGET (attitude FRD->NED, body rates FRD)."""
        sysid, compid = self._target()
        # time_boot_ms: our monotonic clock (ms since the link started) when it was sampled
        at_s = time.monotonic() if sampled_at_s is None else sampled_at_s
        t_ms = int((at_s - self._start_monotonic_s) * 1000.0) & 0xFFFFFFFF
        p = frames.enu_to_ned(setpoint.position_m)
        v = frames.enu_to_ned(setpoint.velocity_m_s)
        a = frames.enu_to_ned(setpoint.acceleration_m_s2)
        q = frames.quat_enu_flu_to_ned_frd(setpoint.quat_wxyz)
        w = frames.flu_to_frd(setpoint.angular_velocity_rad_s)
        # Both parts in one datagram, stamped with one time (the vehicle may date them by it).
        self.send_together([
            mavlink.MAVLink_set_position_target_local_ned_message(
                t_ms, sysid, compid, MAV_FRAME_LOCAL_NED, POSITION_TARGET_TYPEMASK_YAW_IGNORES,
                *p, *v, *a, 0.0, 0.0,
            ),
            mavlink.MAVLink_set_attitude_target_message(
                t_ms, sysid, compid, ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, list(q), *w, 0.0
            ),
        ])  # fmt: skip

    # ------------------------------------------------------------------ parameters
    def _decode_param(self, m: Any) -> ParamValue:
        ptype = int(m.param_type)
        self._param_types[m.param_id] = ptype
        casts = self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
        value = decode_param_value(m.param_value, ptype, casts=casts)
        return ParamValue(m.param_id, value, "int32" if ptype == MAV_PARAM_TYPE_INT32 else "float")

    def _encode_param(self, value: float | int, ptype: int) -> float:
        try:
            casts = self.autopilot == MAV_AUTOPILOT_ARDUPILOTMEGA
            return encode_param_value(value, ptype, casts=casts)
        except ValueError as exc:
            raise ParamError(str(exc)) from None

    async def param_get(self, name: str, *, timeout_s: float = 1.0, retries: int = 3) -> ParamValue:
        """PARAM_REQUEST_READ by name; ParamError if the vehicle does not know it."""
        sysid, compid = self._target()
        _check_param_name(name)
        sub = self._subscribe(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)
        try:
            for _ in range(retries + 1):
                self.send(
                    mavlink.MAVLink_param_request_read_message(sysid, compid, name.encode(), -1)
                )
                m = await self._next(sub, time.monotonic() + timeout_s)
                if m is not None:
                    return self._decode_param(m)
        finally:
            self._unsubscribe(sub)
        raise ParamError(
            f"parameter {name} unknown to the vehicle (no answer after {retries + 1} requests)"
        )

    async def param_set(
        self, name: str, value: float | int, *, timeout_s: float = 1.0, retries: int = 3
    ) -> ParamValue:
        """PARAM_SET and wait for the PARAM_VALUE echo; ParamError if the vehicle kept another
        value (with its STATUSTEXT reason)."""
        sysid, compid = self._target()
        if isinstance(value, float) and not math.isfinite(value):
            raise ParamError(f"value {value!r} for {name} is not finite")
        ptype = self._param_types.get(name)
        if ptype is None:
            ptype = (
                MAV_PARAM_TYPE_INT32
                if (await self.param_get(name)).type == "int32"
                else MAV_PARAM_TYPE_REAL32
            )
        encoded = self._encode_param(value, ptype)
        sub = self._subscribe(
            lambda m: (
                (m.get_type() == "PARAM_VALUE" and m.param_id == name)
                or m.get_type() == "STATUSTEXT"
            )
        )
        texts: list[str] = []
        try:
            for _ in range(retries + 1):
                self.send(
                    mavlink.MAVLink_param_set_message(sysid, compid, name.encode(), encoded, ptype)
                )
                deadline = time.monotonic() + timeout_s
                while (m := await self._next(sub, deadline)) is not None:
                    if m.get_type() == "STATUSTEXT":
                        texts.append(str(m.text))
                        continue
                    got = self._decode_param(m)
                    if _same_value(got.value, value, got.type):
                        return got
                    late = await self._next(sub, time.monotonic() + 0.2)
                    if late is not None and late.get_type() == "STATUSTEXT":
                        texts.append(str(late.text))
                    reason = "; ".join(texts) or f"the vehicle kept {got.value!r}"
                    raise ParamError(f"vehicle refused {name} = {value!r}: {reason}")
        finally:
            self._unsubscribe(sub)
        raise LinkTimeoutError(f"no PARAM_VALUE echo for {name} after {retries + 1} attempts")

    async def param_list(self, *, timeout_s: float = 2.0, retries: int = 3) -> list[ParamValue]:
        """All parameters (PARAM_REQUEST_LIST, then missing indices one by one)."""
        sysid, compid = self._target()
        sub = self._subscribe(lambda m: m.get_type() == "PARAM_VALUE")
        by_index: dict[int, ParamValue] = {}
        count: int | None = None
        try:
            self.send(mavlink.MAVLink_param_request_list_message(sysid, compid))
            for attempt in range(retries + 1):
                deadline = time.monotonic() + timeout_s
                while (m := await self._next(sub, deadline)) is not None:
                    count = int(m.param_count)
                    if 0 <= m.param_index < count:
                        by_index[int(m.param_index)] = self._decode_param(m)
                    if len(by_index) >= count:
                        return [by_index[i] for i in sorted(by_index)]
                    deadline = time.monotonic() + min(timeout_s, 0.5)
                if count is None:
                    if attempt < retries:
                        self.send(mavlink.MAVLink_param_request_list_message(sysid, compid))
                    continue
                for i in range(count):
                    if i not in by_index:
                        self.send(mavlink.MAVLink_param_request_read_message(sysid, compid, b"", i))
        finally:
            self._unsubscribe(sub)
        got = len(by_index)
        raise LinkTimeoutError(
            f"parameter list incomplete: {got} of {count if count is not None else '?'}"
        )

    # ------------------------------------------------------------------ onboard logs
    async def log_list(self, *, timeout_s: float = 2.0, retries: int = 2) -> list[LogEntry]:
        """The vehicle's onboard logs (LOG_REQUEST_LIST / LOG_ENTRY)."""
        sysid, compid = self._target()
        sub = self._subscribe(lambda m: m.get_type() == "LOG_ENTRY")
        entries: dict[int, LogEntry] = {}
        num: int | None = None
        try:
            for _ in range(retries + 1):
                self.send(mavlink.MAVLink_log_request_list_message(sysid, compid, 0, 0xFFFF))
                deadline = time.monotonic() + timeout_s
                while (m := await self._next(sub, deadline)) is not None:
                    num = int(m.num_logs)
                    if num == 0:
                        return []
                    entries[int(m.id)] = LogEntry(int(m.id), int(m.time_utc), int(m.size))
                    if len(entries) >= num:
                        return sorted(entries.values(), key=lambda e: e.id)
                    deadline = time.monotonic() + min(timeout_s, 0.5)
        finally:
            self._unsubscribe(sub)
        if num is not None:
            return sorted(entries.values(), key=lambda e: e.id)
        raise LinkTimeoutError("no LOG_ENTRY answer to LOG_REQUEST_LIST")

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

    def log_download_status(self, log_id: int) -> LogDownload | None:
        return self._downloads.get(log_id)

    async def log_download(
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
        sysid, compid = self._target()
        if size_bytes is None:
            sizes = {e.id: e.size_bytes for e in await self.log_list()}
            if log_id not in sizes:
                raise LinkError(f"the vehicle has no onboard log {log_id}")
            size_bytes = sizes[log_id]
        n_chunks = (size_bytes + LOG_DATA_CHUNK_BYTES - 1) // LOG_DATA_CHUNK_BYTES
        dl = LogDownload(
            log_id, size_bytes, _buffer=bytearray(size_bytes), _have=bytearray(n_chunks)
        )
        dl._last_rx_s = time.monotonic()
        self._downloads[log_id] = dl
        dest = Path(dest)
        try:
            self.send(
                mavlink.MAVLink_log_request_data_message(sysid, compid, log_id, 0, 0xFFFFFFFF)
            )
            attempts = 0
            while dl.received_bytes < size_bytes:
                await asyncio.sleep(0.1)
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
                    self.send(
                        mavlink.MAVLink_log_request_data_message(sysid, compid, log_id, ofs, count)
                    )
                dl._last_rx_s = time.monotonic()
            self.send(mavlink.MAVLink_log_request_end_message(sysid, compid))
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


def _check_param_name(name: str) -> None:
    if not name or len(name) > 16 or not name.isascii():
        raise ParamError(f"parameter name {name!r} must be 1..16 ASCII characters")


def _same_value(got: float | int, wanted: float | int, ptype: str) -> bool:
    if ptype == "int32":
        return int(got) == int(wanted)
    # PARAM_VALUE carries float32: compare at float32 precision.
    as_f32: float = struct.unpack("<f", struct.pack("<f", float(wanted)))[0]
    return math.isclose(float(got), as_f32, rel_tol=1e-6, abs_tol=1e-9)


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums.get(enum, {}).get(int(value))
    return str(entry.name) if entry is not None else f"{enum} {value}"
