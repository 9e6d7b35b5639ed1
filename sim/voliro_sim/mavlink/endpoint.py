"""The simulator's PX4-like MAVLink endpoint: stream scheduling and message dispatch for
the per-service handlers (PX4 splits its MAVLink module the same way):

    commands.py      COMMAND_LONG / COMMAND_INT / SET_MODE (arming, modes, intervals, requests)
    parameters.py    PARAM_REQUEST_LIST / READ / SET, the list answered in bursts
    log_transfer.py  LOG_REQUEST_LIST / DATA / END / ERASE, LOG_DATA rate-limited
    ftp.py           FILE_TRANSFER_PROTOCOL (MAVLink FTP) over the fs root, bursts rate-limited
    mission.py       the mission protocol for mission, fence and rally; MISSION_CURRENT
                     (mission_items.py: PX4's item parsing, conversion to the flight plan)

and, here, the telemetry streams (per link and message, in simulated time), STATUSTEXT, the
offboard setpoints (SET_POSITION_TARGET_LOCAL_NED, SET_ATTITUDE_TARGET), TIMESYNC and the
onboard log's recording.

Threading: none. The endpoint runs inside the simulation loop as the Runner's ``on_tick``
hook; every ``poll_period_s`` of simulated time it drains its UDP sockets (non-blocking),
handles what arrived, sends the telemetry that is due and writes the onboard log. So the
simulator is only ever touched from one thread, lockstep runs stay deterministic for what
the endpoint does, and message rates are in simulated time (like PX4 SITL with a speed
factor). It never computes physics: values come from ``Simulator.snapshot()`` and go to
the Simulator's commands, through ``voliro_core.mavlink.frames`` for NED/FRD.

Offboard setpoints are dated with their arrival: the link's kernel receive time mapped to
simulated time by ``sim_time_at`` (the Runner's schedule, set by whoever runs it; without it,
the time of the poll). The flight software carries each setpoint forward from that time to its
control periods.

Protocol details, rates and field meanings: docs/mavlink.md.
"""

from __future__ import annotations

import heapq
import math
import select
import struct
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.types import Setpoint

from voliro_sim.flight import Runner, Simulator
from voliro_sim.flight.fastloop import FastPeriods
from voliro_sim.mavlink import telemetry
from voliro_sim.mavlink.commands import CommandService
from voliro_sim.mavlink.component_metadata import ComponentMetadata, write_component_metadata
from voliro_sim.mavlink.ftp import FtpService
from voliro_sim.mavlink.ftp_fs import LOG_DIR, FtpFileSystem
from voliro_sim.mavlink.link import (
    MAX_PEERS,
    SYSTEM_ID,
    Address,
    Handler,
    UdpLink,
    addressed_to_us,
)
from voliro_sim.mavlink.log_transfer import LogTransferService
from voliro_sim.mavlink.mission import MissionService
from voliro_sim.mavlink.offboard import (
    FEEDFORWARD_GAP_PERIODS,
    SLOWEST_SETPOINT_PERIOD_S,
    OffboardAssembler,
    RateDifferentiator,
    SenderClock,
    SetpointError,
    max_angular_acceleration_rad_s2,
)
from voliro_sim.mavlink.onboard_log import FlightLogger, LogStore, px4_info, vehicle_uuid
from voliro_sim.mavlink.parameters import ParameterService

# STATUSTEXT.text length (char[50]): longer texts go out in chunks.
STATUSTEXT_LEN = 50
# The same refusal text is sent at most once per this wall time (setpoint floods).
STATUSTEXT_REPEAT_S = 1.0
# Tolerance on simulated time comparisons (sums of the physics step drift by ulps).
_TIME_EPS_S = 1e-6


@dataclass
class EndpointConfig:
    """Where the endpoint listens and sends. Ports 0 bind an ephemeral port (tests)."""

    host: str = "127.0.0.1"  # where the vehicle sends its telemetry
    gcs_port: int = 14550  # the ground station (QGroundControl) listens here
    # MAVSDK listens here (udpin://0.0.0.0:14540); None: no fixed remote, the link sends only
    # to the peers that talk to it (a simulator with no API client streams nothing there).
    api_port: int | None = 14540
    bind_host: str = "127.0.0.1"
    gcs_bind_port: int = 18570  # PX4 SITL's local ports of these two links
    api_bind_port: int = 14580
    # The vehicle's file system (MAVLink FTP; PX4 paths under it, /fs/microsd/... and
    # /etc/extras/...: start() writes the component metadata there); None = none. Its
    # /fs/microsd/log holds the onboard logs.
    fs_root: Path | None = None
    # Onboard ULog root (PX4's <date>/<time>.ulg under it), mounted at /fs/microsd/log;
    # None = <fs_root>/fs/microsd/log, or no onboard logging without an fs root.
    log_dir: Path | None = None
    onboard_logs: bool = True  # False: write none (the file system is served all the same)
    # A second ground-station link, for voliro-gcs beside QGroundControl (like a further PX4
    # SITL MAVLink instance); None: no third link. `voliro-sim run` opens it (14560 <- 18560).
    gcs2_port: int | None = None
    gcs2_bind_port: int = 18560
    home: telemetry.Home = field(default_factory=telemetry.Home)
    poll_period_s: float = 0.004  # simulated time between socket polls (250 Hz)
    ver_sw: str = ""  # reported as ULog ver_sw / AUTOPILOT_VERSION custom version
    signing_key: bytes | None = None  # MAVLink 2 signing secret (32 bytes); None = unsigned


@dataclass
class _Streams:
    """One link's stream table."""

    link: UdpLink
    period_s: dict[int, float]  # message id -> period in simulated s (0 = off)
    next_due_s: dict[int, float]


def _default_periods() -> dict[int, float]:
    return {mid: (1.0 / hz if hz > 0 else 0.0) for mid, (_, hz) in telemetry.STREAMS.items()}


class MavlinkEndpoint:
    """PX4-like MAVLink endpoint for one Simulator, on two or three UDP links (GCS, API and,
    when configured, a second GCS link), each with its own stream table.

    Use ``start()`` (binds the sockets), pass ``on_tick`` to the Runner, ``stop()`` at the end
    (closes the sockets and the open onboard log). Also a context manager.
    """

    def __init__(self, sim: Simulator, config: EndpointConfig | None = None) -> None:
        self.sim = sim
        self.config = config or EndpointConfig()
        c = self.config
        # Each link its own MAVLink channel (sequence counter, signing link id), as PX4's
        # instances are.
        self.gcs = UdpLink(
            "gcs", c.bind_host, c.gcs_bind_port, (c.host, c.gcs_port),
            signing_key=c.signing_key, link_id=0,
        )  # fmt: skip
        self.api = UdpLink(
            "api", c.bind_host, c.api_bind_port,
            (c.host, c.api_port) if c.api_port is not None else None,
            signing_key=c.signing_key, link_id=1,
        )  # fmt: skip
        self.gcs2: UdpLink | None = None
        if c.gcs2_port is not None:
            self.gcs2 = UdpLink(
                "gcs2", c.bind_host, c.gcs2_bind_port, (c.host, c.gcs2_port),
                signing_key=c.signing_key, link_id=2,
            )  # fmt: skip
        self.links: tuple[UdpLink, ...] = tuple(
            link for link in (self.gcs, self.api, self.gcs2) if link is not None
        )
        self._streams = [_Streams(link, _default_periods(), {}) for link in self.links]
        self._streams_of = {st.link.name: st for st in self._streams}
        self._ctx = telemetry.TelemetryContext(
            model=sim.model, home=c.home, params=sim.params, sim_config=sim.config
        )
        # Sensor failures injected by MAV_CMD_INJECT_FAILURE (health.py), seen by the streams.
        self.failures = self._ctx.failures
        # Angular-acceleration feed-forward from the streamed body rates, fitted over one
        # period of the slowest allowed stream (so at least two samples at 50 Hz).
        self._offboard = OffboardAssembler(
            RateDifferentiator(
                max_abs_rad_s2=max_angular_acceleration_rad_s2(sim.model),
                max_gap_s=FEEDFORWARD_GAP_PERIODS * SLOWEST_SETPOINT_PERIOD_S,
                window_s=SLOWEST_SETPOINT_PERIOD_S,
            )
        )
        self._next_poll_s = -math.inf
        self._next_stream_s = -math.inf  # earliest simulated time a stream is due
        self._schedule: list[tuple[float, int, int]] | None = None  # _build_schedule
        self._was_armed = False
        self._recent_texts: dict[str, float] = {}
        # The simulator's version (ULog ver_sw, AUTOPILOT_VERSION middleware_sw_version).
        self.ver_sw = c.ver_sw or _package_version()
        self.parameters = ParameterService(sim.params, self.links, self.status)
        self.store = LogStore(log_root(c))
        self.log_transfer = LogTransferService(
            self.store, self.links, self.status, lambda: sim.armed
        )
        self.ftp = FtpService(FtpFileSystem(c.fs_root, c.log_dir), self.links)
        self.commands = CommandService(self)
        self.missions = MissionService(self)
        info = px4_info(self.ver_sw, ver_hw="VOLIRO_SIM", vehicle_uuid=vehicle_uuid(SYSTEM_ID))
        self.logger = FlightLogger(
            self.store, info, self.parameters.values, sim.model, c.home, sim.params.type_of
        )
        sim.params.add_listener(self.logger.parameter_changed)  # changes in flight, as PX4
        self._handlers: dict[str, Handler] = {
            **self.commands.handlers(),
            "SET_POSITION_TARGET_LOCAL_NED": self._on_position_target,
            "SET_ATTITUDE_TARGET": self._on_attitude_target,
            **self.parameters.handlers(),
            "TIMESYNC": self._on_timesync,
            **self.missions.handlers(),
            **self.log_transfer.handlers(),
            **self.ftp.handlers(),
        }
        # What each link sends after its streams, every poll: list answers, then log data.
        self._services_out: tuple[Callable[[UdpLink], None], ...] = (
            self.parameters.poll,
            self.log_transfer.poll,
            self.ftp.poll,
            self.missions.poll,
        )
        # perf_counter time -> simulated time (Runner.sim_time_at); None: date by the poll.
        self.sim_time_at: Callable[[float], float | None] | None = None
        self._arrived_perf_s = 0.0  # arrival of the message being handled
        self._sender_clocks: dict[tuple[str, int, int], SenderClock] = {}
        self.started = False
        # Written by start() when config.fs_root is set (COMPONENT_METADATA answers with it).
        self.component_metadata: ComponentMetadata | None = None
        self.stream_errors = 0  # stream samples skipped because a value could not be encoded

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        if self.config.fs_root is not None:  # PX4's storage and log root exist on a vehicle
            self.config.fs_root.joinpath(*LOG_DIR.strip("/").split("/")).mkdir(
                parents=True, exist_ok=True
            )
            self.component_metadata = write_component_metadata(
                self.config.fs_root, self.sim.params.specs()
            )
        try:
            for link in self.links:
                link.open()
        except OSError:
            for link in self.links:
                link.close()
            raise
        self.started = True

    def stop(self) -> None:
        self.logger.close()
        self.ftp.close()
        for link in self.links:
            link.close()
        self.started = False

    def __enter__(self) -> MavlinkEndpoint:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def gcs_address(self) -> Address:
        return self.gcs.local_address

    @property
    def api_address(self) -> Address:
        return self.api.local_address

    @property
    def gcs2_address(self) -> Address | None:
        return None if self.gcs2 is None else self.gcs2.local_address

    # ------------------------------------------------------------------ the tick
    def on_tick(self, sim: Simulator) -> None:
        """Runner hook: poll, handle, stream; cheap when no poll is due."""
        t = sim.time_s
        if t + _TIME_EPS_S < self._next_poll_s:
            return
        self._next_poll_s = t + self.config.poll_period_s
        self._ctx.sim_config = sim.config  # SIM_ parameters may have rebuilt the world
        self.poll()

    def next_due_s(self) -> float:
        """The simulated time of the next stream or onboard-log sample: a Runner's compiled
        block of control periods ends at the period that reaches it (flight.runner)."""
        return min(self._next_stream_s, self.logger.next_sample_s)

    def poll(self) -> None:
        """One round of I/O: receive and handle, then status texts, logs, telemetry, and what
        the services have queued (parameter lists, log data)."""
        for link in self._readable_links():
            for msg, addr, arrived_perf_s in link.receive():
                self._arrived_perf_s = arrived_perf_s
                try:
                    handler = self._handlers.get(msg.get_type())
                    if handler is not None:
                        handler(link, msg, addr)
                except Exception as exc:  # a bug on one message must not stop the vehicle
                    self.status(mavlink.MAV_SEVERITY_ERROR, f"{msg.get_type()} failed: {exc}")
        t = self.sim.time_s
        texts = self.sim.pop_status_texts()
        # Most ticks have nothing due: skip the snapshot and the stream table then.
        if not (
            texts
            or t + _TIME_EPS_S >= self._next_stream_s
            or self.sim.armed != self._was_armed
            or self.logger.due(t)
        ):
            for link in self.links:
                for send_due in self._services_out:
                    send_due(link)
            return
        snap = self.sim.snapshot()
        self._ctx.new_sample()
        # The log first, so that the text of an arming ("Armed") lands in the new file.
        self._update_log(snap)
        for severity, text in texts:
            self._broadcast_status(severity, text, snap.boot_time_us)
        self._send_due_streams(t, snap)
        for link in self.links:
            for send_due in self._services_out:
                send_due(link)

    def _readable_links(self) -> list[UdpLink]:
        """The links with datagrams waiting: one select for all of them instead of a read
        that fails on each link at every poll (2,500 polls a second at 10x)."""
        fds = [fd for link in self.links if (fd := link.fileno()) >= 0]
        if not fds:
            return []
        readable = set(select.select(fds, [], [], 0.0)[0])
        return [link for link in self.links if link.fileno() in readable]

    def _send_due_streams(self, t: float, snap: Any) -> None:
        """Every stream due at ``t``, in order of due time; at 10x real time the GCS link's
        dozen 50 Hz streams make a walk over every table on every poll a cost of its own."""
        if self._schedule is None:
            self._schedule = self._build_schedule(t)
        heap = self._schedule
        built: dict[int, list[Any]] = {}  # a stream due on several links is built once
        sent: list[tuple[float, int, int]] = []
        while heap and heap[0][0] <= t + _TIME_EPS_S:
            due, index, mid = heapq.heappop(heap)
            st = self._streams[index]
            # Keep the phase, but never build a backlog after a pause.
            due = st.next_due_s[mid] = max(due + st.period_s[mid], t)
            sent.append((due, index, mid))
            if not st.link.peers():
                continue  # a link without a remote that nobody talks to: nothing to build
            msgs = built.get(mid)
            if msgs is None:
                msgs = built[mid] = self._build_stream(st.link, mid, snap)
            for buf in self._pack_sample(st.link, msgs):
                st.link.send_packed(buf)
        for entry in sent:  # after the loop: a due time of t must wait for the next poll
            heapq.heappush(heap, entry)
        self._next_stream_s = heap[0][0] if heap else math.inf

    def _build_schedule(self, t: float) -> list[tuple[float, int, int]]:
        """The streams that are on, as a heap of (due time, link index, message id); a stream
        keeps its phase, a new one is due now."""
        heap = [
            (st.next_due_s.get(mid, t), index, mid)
            for index, st in enumerate(self._streams)
            for mid, period in st.period_s.items()
            if period > 0.0
        ]
        heapq.heapify(heap)
        return heap

    def _build_stream(self, link: UdpLink, mid: int, snap: Any) -> list[Any]:
        try:
            return list(telemetry.STREAMS[mid][0](link.mav, snap, self._ctx))
        except (ValueError, OverflowError):
            # A non-finite state (a diverged or crashed simulation) that a field cannot carry:
            # skip this sample of the stream rather than stop the loop.
            self.stream_errors += 1
            return []

    def _pack_sample(self, link: UdpLink, msgs: list[Any]) -> list[bytes]:
        """A stream sample's messages packed on ``link``'s channel (each link has its own
        sequence numbers); none, and no sequence number used, when a value cannot be packed."""
        seq = link.mav.seq
        try:
            return [link.pack(m) for m in msgs]
        except (ValueError, OverflowError, struct.error):
            link.mav.seq = seq
            self.stream_errors += 1
            return []

    # ------------------------------------------------------------------ stream table
    def set_stream_interval(self, link: UdpLink, mid: int, interval_us: float) -> None:
        """MAV_CMD_SET_MESSAGE_INTERVAL for a streamed message on one link: < 0 off, 0 the
        default rate, else the interval (never below the poll period)."""
        st = self._streams_of[link.name]
        if interval_us < 0:
            st.period_s[mid] = 0.0
        elif interval_us == 0:
            hz = telemetry.STREAMS[mid][1]
            st.period_s[mid] = 1.0 / hz if hz > 0 else 0.0
        else:
            st.period_s[mid] = max(interval_us * 1e-6, self.config.poll_period_s)
        st.next_due_s.pop(mid, None)
        self._schedule = None
        self._next_stream_s = -math.inf

    def stream_interval_us(self, link: UdpLink, mid: int) -> int:
        """A streamed message's interval on one link as MESSAGE_INTERVAL reports it (-1 off)."""
        period = self._streams_of[link.name].period_s[mid]
        return round(period * 1e6) if period > 0 else -1

    def send_stream(self, link: UdpLink, mid: int, to: Address) -> None:
        """One sample of a streamed message, now, to one address (MAV_CMD_REQUEST_MESSAGE)."""
        snap = self.sim.snapshot()
        self._ctx.new_sample()
        for out in telemetry.STREAMS[mid][0](link.mav, snap, self._ctx):
            link.send(out, to=to)

    # ------------------------------------------------------------------ status texts
    def status(self, severity: int, text: str) -> None:
        """An endpoint message (a refusal): to every link, and into the onboard log; the same
        text at most once per STATUSTEXT_REPEAT_S."""
        now = time.monotonic()
        last = self._recent_texts.get(text)
        if last is not None and now - last < STATUSTEXT_REPEAT_S:
            return
        self._recent_texts[text] = now
        if len(self._recent_texts) > 256:
            self._recent_texts = {k: v for k, v in self._recent_texts.items() if now - v < 10.0}
        self._broadcast_status(severity, text, self.sim.boot_time_us)

    def _broadcast_status(self, severity: int, text: str, boot_time_us: int) -> None:
        self.logger.log_text(severity, boot_time_us, text)
        data = text.encode("utf-8", "replace")
        chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, max(len(data), 1), STATUSTEXT_LEN)]
        # Texts longer than one message are chunked with a shared non-zero id (MAVLink spec).
        text_id = (hash(text) & 0xFFFF) or 1 if len(chunks) > 1 else 0
        for link in self.links:
            for seq, chunk in enumerate(chunks):
                link.send(link.mav.statustext_encode(severity, chunk, text_id, seq))

    def flush_sim_texts(self) -> list[str]:
        """Send the simulator's pending texts now (a command's reason before its ACK); returns
        them."""
        texts = self.sim.pop_status_texts()
        if texts:
            snap = self.sim.snapshot()
            self._update_log(snap)  # an arming opens the log first, so "Armed" is in it
            for severity, text in texts:
                self._broadcast_status(severity, text, int(snap.boot_time_us))
        return [t for _, t in texts]

    # ------------------------------------------------------------------ offboard
    def _on_position_target(self, link: UdpLink, msg: Any, addr: Address) -> None:
        self._on_target(msg, addr, self._offboard.position_target)

    def _on_attitude_target(self, link: UdpLink, msg: Any, addr: Address) -> None:
        self._on_target(msg, addr, self._offboard.attitude_target)

    def _on_target(self, msg: Any, addr: Address, assemble: Callable[..., Setpoint]) -> None:
        """A SET_*_TARGET: combined into the 6-DOF setpoint for the time it was sampled."""
        if not addressed_to_us(msg):
            return
        sim = self.sim  # its accessors, not a snapshot: two setpoint messages a wall period
        valid_s = self._setpoint_time(msg, addr, sim.time_s)
        try:
            sp = assemble(msg, sim.estimate, sim.setpoint, valid_s)
        except SetpointError as exc:
            self.status(mavlink.MAV_SEVERITY_WARNING, str(exc))
            return
        self.sim.set_offboard_setpoint(sp, valid_s)

    def _setpoint_time(self, msg: Any, addr: Address, now_s: float) -> float:
        """Simulated time a setpoint holds its values for, never after now: its sender's stamp
        on our clock (SenderClock) from its arrival. In real time the arrival is a period or
        two before now (the loop computes a period ahead of the wall clock, and the poll reads
        what came during the last sleep); in lockstep, without a wall clock, it is now."""
        mapped = None if self.sim_time_at is None else self.sim_time_at(self._arrived_perf_s)
        if mapped is None or not math.isfinite(mapped):
            return now_s
        arrived_s = min(now_s, mapped)
        key = (addr[0], addr[1], int(msg.get_srcSystem()))
        clock = self._sender_clocks.get(key)
        if clock is None:
            if len(self._sender_clocks) >= len(self.links) * MAX_PEERS:  # every link's peers
                self._sender_clocks.pop(next(iter(self._sender_clocks)))
            clock = self._sender_clocks[key] = SenderClock()
        return clock.valid_at(int(msg.time_boot_ms), arrived_s)

    # ------------------------------------------------------------------ time
    def _on_timesync(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if msg.tc1 != 0:
            return  # a reply to a request of ours; we send none
        now_ns = self.sim.boot_time_us * 1000
        link.send(link.mav.timesync_encode(now_ns, msg.ts1), to=addr)

    # ------------------------------------------------------------------ onboard logs
    def _update_log(self, snap: Any) -> None:
        armed = bool(snap.armed)
        if armed and not self._was_armed:
            self.logger.start(int(snap.boot_time_us))
        elif not armed and self._was_armed:
            self.logger.sample(snap)
            self.logger.close()
        self._was_armed = armed
        if self.logger.due(float(snap.time_s)):
            self.logger.sample(snap)


def endpoint_runner(endpoint: MavlinkEndpoint, speed: float | None) -> Runner:
    """The Runner that drives ``endpoint``'s simulator (``voliro-sim run``): the endpoint's
    poll after every block of control periods, compiled blocks that end at its next stream or
    log sample (flight.runner), received setpoints dated by the schedule."""
    sim = endpoint.sim
    runner = Runner(sim, speed, endpoint.on_tick, fast=FastPeriods(sim),
                    next_due=endpoint.next_due_s)
    endpoint.sim_time_at = runner.sim_time_at
    return runner


def log_root(config: EndpointConfig) -> Path | None:
    """Where the onboard logs go: ``log_dir``, else ``<fs_root>/fs/microsd/log``."""
    if not config.onboard_logs:
        return None
    if config.log_dir is not None:
        return config.log_dir
    if config.fs_root is not None:
        return config.fs_root.joinpath(*LOG_DIR.strip("/").split("/"))
    return None


def _package_version() -> str:
    try:
        from importlib.metadata import version

        return version("voliro-sim")
    except Exception:
        return "0"
