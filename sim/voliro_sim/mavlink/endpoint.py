"""The simulator's PX4-like MAVLink endpoint: translates MAVLink to Simulator calls and back.

Threading: none. The endpoint runs inside the simulation loop as the Runner's ``on_tick``
hook; every ``poll_period_s`` of simulated time it drains its UDP sockets (non-blocking),
handles what arrived, sends the telemetry that is due and writes the onboard log. So the
simulator is only ever touched from one thread, lockstep runs stay deterministic for what
the endpoint does, and message rates are in simulated time (like PX4 SITL with a speed
factor). It never computes physics: values come from ``Simulator.snapshot()`` and go to
the Simulator's commands, through ``frames.py`` for NED/FRD.

Offboard setpoints are dated with their arrival: the link's kernel receive time mapped to
simulated time by ``sim_time_at`` (the Runner's schedule, set by whoever runs it; without it,
the time of the poll). The flight software carries each setpoint forward from that time to its
control periods.

Protocol details, rates and field meanings: docs/mavlink.md.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from voliro_core.mavlink import px4
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    decode_param_id,
    encode_param_value,
    int32_of_bytes,
)
from voliro_core.mavlink.px4 import (
    FORCE_ARM_DISARM_MAGIC,
    LOG_DATA_CHUNK_BYTES,
    AutoSubMode,
    MainMode,
)
from voliro_core.types import Setpoint

from voliro_sim.flight import CommandResult, FlightMode, Simulator
from voliro_sim.mavlink import modes, telemetry
from voliro_sim.mavlink.link import COMPONENT_ID, MAX_PEERS, SYSTEM_ID, Address, UdpLink
from voliro_sim.mavlink.offboard import (
    FEEDFORWARD_GAP_PERIODS,
    SLOWEST_SETPOINT_PERIOD_S,
    OffboardAssembler,
    RateDifferentiator,
    SenderClock,
    SetpointError,
    max_angular_acceleration_rad_s2,
)
from voliro_sim.mavlink.onboard_log import FlightLogger, LogEntry, LogStore

# MAVLink 2 param_id length and STATUSTEXT text length.
STATUSTEXT_LEN = 50
# PARAM_VALUE messages sent per link and poll while answering PARAM_REQUEST_LIST.
PARAM_BURST = 20
# LOG_DATA throughput per link in wall time and the burst allowed in one poll.
LOG_DATA_BYTES_PER_S = 2_000_000.0
LOG_DATA_MAX_BURST = 64
# The same refusal text is sent at most once per this wall time (setpoint floods).
STATUSTEXT_REPEAT_S = 1.0
# PX4 version whose behaviour this endpoint follows, reported in AUTOPILOT_VERSION so that
# ground stations enable their PX4 code paths (encoded major<<24 | minor<<16 | patch<<8 | type).
PX4_COMPAT_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
)
# Tolerance on simulated time comparisons (sums of the physics step drift by ulps).
_TIME_EPS_S = 1e-6
_INT_PARAM_TYPES = {
    mavlink.MAV_PARAM_TYPE_UINT8,
    mavlink.MAV_PARAM_TYPE_INT8,
    mavlink.MAV_PARAM_TYPE_UINT16,
    mavlink.MAV_PARAM_TYPE_INT16,
    mavlink.MAV_PARAM_TYPE_UINT32,
    mavlink.MAV_PARAM_TYPE_INT32,
}


@dataclass
class EndpointConfig:
    """Where the endpoint listens and sends. Ports 0 bind an ephemeral port (tests)."""

    host: str = "127.0.0.1"  # where the vehicle sends its telemetry
    gcs_port: int = 14550  # ground station (QGroundControl, voliro-gcs) listens here
    api_port: int = 14540  # MAVSDK listens here (udpin://0.0.0.0:14540)
    bind_host: str = "127.0.0.1"
    gcs_bind_port: int = 18570  # PX4 SITL's local ports of the two links
    api_bind_port: int = 14580
    log_dir: Path | None = None  # onboard ULog files; None = no onboard logging
    home: telemetry.Home = field(default_factory=telemetry.Home)
    poll_period_s: float = 0.004  # simulated time between socket polls (250 Hz)
    ver_sw: str = ""  # reported as ULog ver_sw / AUTOPILOT_VERSION custom version


@dataclass
class _Transfer:
    entry: LogEntry
    data: bytes
    offset: int
    end: int
    to: Address


@dataclass
class _LinkState:
    link: UdpLink
    period_s: dict[int, float]  # message id -> period in simulated s (0 = off)
    next_due_s: dict[int, float]
    params_pending: deque[tuple[int, Address]] = field(default_factory=deque)
    transfer: _Transfer | None = None
    log_tokens: float = 0.0
    log_wall_s: float = field(default_factory=time.monotonic)


def _default_periods() -> dict[int, float]:
    return {mid: (1.0 / hz if hz > 0 else 0.0) for mid, (_, hz) in telemetry.STREAMS.items()}



class MavlinkEndpoint:
    """PX4-like MAVLink endpoint for one Simulator, on two UDP links (GCS and API).

    Use ``start()`` (binds the sockets), pass ``on_tick`` to the Runner, ``stop()`` at the end
    (closes the sockets and the open onboard log). Also a context manager.
    """

    def __init__(self, sim: Simulator, config: EndpointConfig | None = None) -> None:
        self.sim = sim
        self.config = config or EndpointConfig()
        c = self.config
        encoder = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self.gcs = UdpLink("gcs", c.bind_host, c.gcs_bind_port, (c.host, c.gcs_port), encoder)
        self.api = UdpLink("api", c.bind_host, c.api_bind_port, (c.host, c.api_port), encoder)
        self._links = [
            _LinkState(self.gcs, _default_periods(), {}),
            _LinkState(self.api, _default_periods(), {}),
        ]
        self._ctx = telemetry.TelemetryContext(model=sim.model, home=c.home)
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
        self._was_armed = False
        self._recent_texts: dict[str, float] = {}
        self.store = LogStore(c.log_dir)
        info: dict[str, str | int | float] = {
            "sys_name": "VoliroX SIL",
            "ver_hw": "VOLIRO_SIM",
            "ver_sw": c.ver_sw or _package_version(),
            "sys_os_name": "voliro-sim",
            "time_ref_utc": 0,
        }
        self.logger = FlightLogger(self.store, info, self._param_values)
        self._param_names: list[str] = list(sim.params.names())
        self._param_index = {n: i for i, n in enumerate(self._param_names)}
        # perf_counter time -> simulated time (Runner.sim_time_at); None: date by the poll.
        self.sim_time_at: Callable[[float], float | None] | None = None
        self._arrived_perf_s = 0.0  # arrival of the message being handled
        self._sender_clocks: dict[tuple[str, int, int], SenderClock] = {}
        self.started = False
        self.stream_errors = 0  # stream samples skipped because a value could not be encoded

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        try:
            for ls in self._links:
                ls.link.open()
        except OSError:
            for ls in self._links:
                ls.link.close()
            raise
        self.started = True

    def stop(self) -> None:
        self.logger.close()
        for ls in self._links:
            ls.link.close()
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

    # ------------------------------------------------------------------ the tick
    def on_tick(self, sim: Simulator) -> None:
        """Runner hook: poll, handle, stream; cheap when no poll is due."""
        t = sim.time_s
        if t + _TIME_EPS_S < self._next_poll_s:
            return
        self._next_poll_s = t + self.config.poll_period_s
        self.poll()

    def poll(self) -> None:
        """One round of I/O: receive and handle, then status texts, logs, telemetry."""
        for ls in self._links:
            for msg, addr, arrived_perf_s in ls.link.receive():
                self._arrived_perf_s = arrived_perf_s
                try:
                    self._handle(ls, msg, addr)
                except Exception as exc:  # a bug on one message must not stop the vehicle
                    self._status(mavlink.MAV_SEVERITY_ERROR, f"{msg.get_type()} failed: {exc}")
        t = self.sim.time_s
        texts = self.sim.pop_status_texts()
        # Most ticks have nothing due: skip the snapshot and the stream table then.
        if not (
            texts
            or t + _TIME_EPS_S >= self._next_stream_s
            or self.sim.armed != self._was_armed
            or self.logger.due(t)
        ):
            for ls in self._links:
                self._send_params(ls)
                self._send_log_data(ls)
            return
        snap = self.sim.snapshot()
        # The log first, so that the text of an arming ("Armed") lands in the new file.
        self._update_log(snap)
        for severity, text in texts:
            self._broadcast_status(severity, text, snap.boot_time_us)
        packed: dict[int, list[bytes]] = {}  # a stream due on both links is built once
        next_stream_s = math.inf
        for ls in self._links:
            for mid, period in ls.period_s.items():
                if period <= 0.0:
                    continue
                due = ls.next_due_s.get(mid, t)
                if t + _TIME_EPS_S >= due:
                    # Keep the phase, but never build a backlog after a pause.
                    due = ls.next_due_s[mid] = max(due + period, t)
                    bufs = packed.get(mid)
                    if bufs is None:
                        bufs = packed[mid] = self._build_stream(ls, mid, snap)
                    for buf in bufs:
                        ls.link.send_packed(buf)
                next_stream_s = min(next_stream_s, due)
            self._send_params(ls)
            self._send_log_data(ls)
        self._next_stream_s = next_stream_s

    def _build_stream(self, ls: _LinkState, mid: int, snap: Any) -> list[bytes]:
        try:
            msgs = telemetry.STREAMS[mid][0](ls.link.mav, snap, self._ctx)
        except (ValueError, OverflowError):
            # A non-finite state (a diverged or crashed simulation) that a field cannot carry:
            # skip this sample of the stream rather than stop the loop.
            self.stream_errors += 1
            return []
        return [ls.link.pack(m) for m in msgs]

    # ------------------------------------------------------------------ dispatch
    def _handle(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        kind = msg.get_type()
        handler = _HANDLERS.get(kind)
        if handler is not None:
            handler(self, ls, msg, addr)

    @staticmethod
    def _for_us(msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, SYSTEM_ID) and tc in (0, COMPONENT_ID)

    # ------------------------------------------------------------------ status texts
    def _status(self, severity: int, text: str) -> None:
        """An endpoint message (a refusal): to every link, and into the onboard log."""
        now = time.monotonic()
        last = self._recent_texts.get(text)
        if last is not None and now - last < STATUSTEXT_REPEAT_S:
            return
        self._recent_texts[text] = now
        if len(self._recent_texts) > 256:
            self._recent_texts = {k: v for k, v in self._recent_texts.items() if now - v < 10.0}
        self._broadcast_status(severity, text, int(self.sim.snapshot().boot_time_us))

    def _broadcast_status(self, severity: int, text: str, boot_time_us: int) -> None:
        self.logger.log_text(severity, boot_time_us, text)
        data = text.encode("utf-8", "replace")
        chunks = [data[i : i + STATUSTEXT_LEN] for i in range(0, max(len(data), 1), STATUSTEXT_LEN)]
        # Texts longer than one message are chunked with a shared non-zero id (MAVLink spec).
        text_id = (hash(text) & 0xFFFF) or 1 if len(chunks) > 1 else 0
        for ls in self._links:
            for seq, chunk in enumerate(chunks):
                ls.link.send(ls.link.mav.statustext_encode(severity, chunk, text_id, seq))

    # ------------------------------------------------------------------ commands
    def _on_command_long(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        params = [
            msg.param1,
            msg.param2,
            msg.param3,
            msg.param4,
            msg.param5,
            msg.param6,
            msg.param7,
        ]
        self._command(ls, addr, msg, int(msg.command), params, frame=None)

    def _on_command_int(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        params = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        self._command(ls, addr, msg, int(msg.command), params, frame=int(msg.frame))

    def _command(
        self,
        ls: _LinkState,
        addr: Address,
        msg: Any,
        command: int,
        p: list[float],
        frame: int | None,
    ) -> None:
        handler = _COMMANDS.get(command)
        if handler is None:
            result = mavlink.MAV_RESULT_UNSUPPORTED
        else:
            try:
                result = handler(self, ls, addr, p, frame)
            except Exception as exc:
                self._status(mavlink.MAV_SEVERITY_ERROR, f"command {command} failed: {exc}")
                result = mavlink.MAV_RESULT_FAILED
        ack = ls.link.mav.command_ack_encode(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        ls.link.send(ack, to=addr)

    def _result(self, r: CommandResult, severity: int = mavlink.MAV_SEVERITY_WARNING) -> int:
        # The simulator's own texts (its refusal reason among them) go out before the ACK.
        said = self._flush_sim_texts()
        if r.accepted:
            return int(mavlink.MAV_RESULT_ACCEPTED)
        reason = r.reason or "command denied"
        if reason not in said:
            self._status(severity, reason)
        return int(mavlink.MAV_RESULT_DENIED)

    def _flush_sim_texts(self) -> list[str]:
        texts = self.sim.pop_status_texts()
        if texts:
            snap = self.sim.snapshot()
            self._update_log(snap)  # an arming opens the log first, so "Armed" is in it
            for severity, text in texts:
                self._broadcast_status(severity, text, int(snap.boot_time_us))
        return [t for _, t in texts]

    def _deny(self, reason: str) -> int:
        self._status(mavlink.MAV_SEVERITY_WARNING, reason)
        return int(mavlink.MAV_RESULT_DENIED)

    def _cmd_arm_disarm(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        force = p[1] == FORCE_ARM_DISARM_MAGIC
        if p[0] == 1.0:
            # Force-arming is accepted as a normal arm: the simulator keeps its checks.
            return self._result(self.sim.arm(), mavlink.MAV_SEVERITY_CRITICAL)
        if p[0] == 0.0:
            return self._result(self.sim.disarm(force=force), mavlink.MAV_SEVERITY_CRITICAL)
        return self._deny(f"arm/disarm: param1 must be 0 or 1, got {p[0]!r}")

    def _cmd_takeoff(self, ls: _LinkState, addr: Address, p: list[float], frame: int | None) -> int:
        alt = p[6]
        altitude_m: float | None = None
        if math.isfinite(alt):
            relative = frame in (
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                mavlink.MAV_FRAME_LOCAL_NED,
            )
            # PX4: param7 is AMSL for COMMAND_LONG; COMMAND_INT says so by its frame.
            altitude_m = alt if relative else alt - self.config.home.alt_amsl_m
        return self._result(self.sim.takeoff(altitude_m), mavlink.MAV_SEVERITY_CRITICAL)

    def _cmd_land(self, ls: _LinkState, addr: Address, p: list[float], frame: int | None) -> int:
        return self._result(self.sim.land())

    def _cmd_hold(self, ls: _LinkState, addr: Address, p: list[float], frame: int | None) -> int:
        return self._result(self.sim.hold())

    def _cmd_mission_start(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        return self._start_playback()

    def _start_playback(self) -> int:
        # The flight software flies the built-in chosen by VX_TRAJ (and refuses with a reason).
        return self._result(self.sim.set_mode(FlightMode.PLAYBACK))

    def _cmd_set_mode(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        base = p[0]
        if not math.isfinite(base) or not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._deny("set mode: only PX4 custom modes (base mode CUSTOM_MODE_ENABLED)")
        if not (math.isfinite(p[1]) and math.isfinite(p[2])):
            return self._deny("set mode: main/sub mode must be finite")
        return self._switch_mode(int(p[1]), int(p[2]))

    def _switch_mode(self, main: int, sub: int) -> int:
        if main == MainMode.OFFBOARD:
            # The flight software refuses unless setpoints are streaming (PX4's offboard signal).
            return self._result(self.sim.set_mode(FlightMode.OFFBOARD))
        if main == MainMode.AUTO:
            if sub == AutoSubMode.LOITER:
                return self._result(self.sim.hold())
            if sub == AutoSubMode.TAKEOFF:
                return self._result(self.sim.takeoff(None))
            if sub == AutoSubMode.LAND:
                return self._result(self.sim.land())
            if sub == AutoSubMode.MISSION:
                return self._start_playback()
        return self._deny(f"mode {px4.mode_name(main, sub)} is not available on VoliroX")

    def _cmd_set_message_interval(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return self._deny("set message interval: params must be finite")
        mid, interval_us = int(p[0]), p[1]
        if mid not in telemetry.STREAMS:
            return self._deny(f"set message interval: message {mid} is not streamed")
        if interval_us < 0:
            ls.period_s[mid] = 0.0
        elif interval_us == 0:
            hz = telemetry.STREAMS[mid][1]
            ls.period_s[mid] = 1.0 / hz if hz > 0 else 0.0
        else:
            ls.period_s[mid] = max(interval_us * 1e-6, self.config.poll_period_s)
        ls.next_due_s.pop(mid, None)
        self._next_stream_s = -math.inf
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_get_message_interval(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        mid = int(p[0]) if math.isfinite(p[0]) else -1
        if mid not in telemetry.STREAMS:
            interval_us = 0  # 0: not available
        else:
            period = ls.period_s[mid]
            interval_us = round(period * 1e6) if period > 0 else -1
        ls.link.send(ls.link.mav.message_interval_encode(max(mid, 0), interval_us), to=addr)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_request_message(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        if not math.isfinite(p[0]):
            return self._deny("request message: param1 must be a message id")
        return self._send_requested(ls, addr, int(p[0]))

    def _send_requested(self, ls: _LinkState, addr: Address, mid: int) -> int:
        mav = ls.link.mav
        if mid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            ls.link.send(self._autopilot_version(mav), to=addr)
        elif mid == mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION:
            ls.link.send(mav.protocol_version_encode(200, 100, 200, [0] * 8, [0] * 8), to=addr)
        elif mid in telemetry.STREAMS:
            snap = self.sim.snapshot()
            for out in telemetry.STREAMS[mid][0](mav, snap, self._ctx):
                ls.link.send(out, to=addr)
        else:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_autopilot_capabilities(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        ls.link.send(self._autopilot_version(ls.link.mav), to=addr)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_protocol_version(
        self, ls: _LinkState, addr: Address, p: list[float], frame: int | None
    ) -> int:
        return self._send_requested(ls, addr, mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION)

    def _autopilot_version(self, mav: Any) -> Any:
        # flight_sw_version: the PX4 release whose behaviour is followed; the simulator's own
        # version goes in middleware_sw_version (same encoding).
        return mav.autopilot_version_encode(
            CAPABILITIES,
            PX4_COMPAT_VERSION,
            _encode_version(self.config.ver_sw or _package_version()),
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0,
            0,
            SYSTEM_ID,
            [0] * 18,
        )

    # ------------------------------------------------------------------ SET_MODE (legacy)
    def _on_set_mode(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if msg.target_system not in (0, SYSTEM_ID):
            return
        if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._deny("set mode: only PX4 custom modes (base mode CUSTOM_MODE_ENABLED)")
            return
        self._switch_mode(*px4.decode_custom_mode(int(msg.custom_mode)))

    # ------------------------------------------------------------------ offboard
    def _on_position_target(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        self._on_target(msg, addr, self._offboard.position_target)

    def _on_attitude_target(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        self._on_target(msg, addr, self._offboard.attitude_target)

    def _on_target(self, msg: Any, addr: Address, assemble: Callable[..., Setpoint]) -> None:
        """A SET_*_TARGET: combined into the 6-DOF setpoint for the time it was sampled."""
        if not self._for_us(msg):
            return
        snap = self.sim.snapshot()
        valid_s = self._setpoint_time(msg, addr, snap.time_s)
        try:
            sp = assemble(msg, snap.estimate, snap.setpoint, valid_s)
        except SetpointError as exc:
            self._status(mavlink.MAV_SEVERITY_WARNING, str(exc))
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
            if len(self._sender_clocks) >= 2 * MAX_PEERS:  # the peers of both links
                self._sender_clocks.pop(next(iter(self._sender_clocks)))
            clock = self._sender_clocks[key] = SenderClock()
        return clock.valid_at(int(msg.time_boot_ms), arrived_s)

    # ------------------------------------------------------------------ parameters
    def _param_values(self) -> dict[str, int | float]:
        return {n: self.sim.params.get(n) for n in self._param_names}

    def _param_value_msg(self, mav: Any, name: str) -> Any:
        value = self.sim.params.get(name)
        if self.sim.params.type_of(name) == "int32":
            wire = encode_param_value(int(value), MAV_PARAM_TYPE_INT32)
            ptype = MAV_PARAM_TYPE_INT32
        else:
            wire, ptype = float(value), mavlink.MAV_PARAM_TYPE_REAL32
        return mav.param_value_encode(
            name.encode("ascii"), wire, ptype, len(self._param_names), self._param_index[name]
        )

    def _on_param_request_list(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        ls.params_pending.extend((i, addr) for i in range(len(self._param_names)))

    def _send_params(self, ls: _LinkState) -> None:
        for _ in range(min(PARAM_BURST, len(ls.params_pending))):
            index, addr = ls.params_pending.popleft()
            ls.link.send(self._param_value_msg(ls.link.mav, self._param_names[index]), to=addr)

    def _on_param_request_read(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if msg.param_index >= 0:
            if msg.param_index >= len(self._param_names):
                return  # PX4 stays silent on unknown parameters
            name = self._param_names[msg.param_index]
        else:
            name = decode_param_id(msg.param_id)
            if name not in self._param_index:
                return
        ls.link.send(self._param_value_msg(ls.link.mav, name), to=addr)

    def _on_param_set(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        name = decode_param_id(msg.param_id)
        if name not in self._param_index:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"param set: unknown parameter {name!r}")
            return
        value: float | int
        raw = _raw_payload(msg)[0:4]  # param_value's bytes exactly as sent
        if self.sim.params.type_of(name) == "int32":
            if msg.param_type in _INT_PARAM_TYPES:
                value = int32_of_bytes(raw)
            else:
                value = float(msg.param_value)
        else:
            value = float(msg.param_value)
            if msg.param_type in _INT_PARAM_TYPES:
                value = float(int32_of_bytes(raw))
        reason = self.sim.params.set(name, value)
        if reason is not None:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"param {name} refused: {reason}")
        # Echo the (new or unchanged) value on every link, as PX4 does.
        for other in self._links:
            other.link.send(self._param_value_msg(other.link.mav, name))

    # ------------------------------------------------------------------ time, missions
    def _on_timesync(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if msg.tc1 != 0:
            return  # a reply to a request of ours; we send none
        now_ns = int(self.sim.snapshot().boot_time_us) * 1000
        ls.link.send(
            ls.link.mav.timesync_encode(now_ns, msg.ts1),
            to=addr,
        )

    def _on_mission_request_list(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        # No uploadable missions: PLAYBACK flies the built-in chosen by VX_TRAJ.
        count = ls.link.mav.mission_count_encode(
            msg.get_srcSystem(), msg.get_srcComponent(), 0, msg.mission_type
        )
        ls.link.send(count, to=addr)

    # ------------------------------------------------------------------ onboard logs
    def _update_log(self, snap: Any) -> None:
        armed = bool(snap.armed)
        if armed and not self._was_armed:
            self.logger.start(int(snap.boot_time_us))
        elif not armed and self._was_armed:
            self.logger.sample(snap, self._nav_state(snap))
            self.logger.close()
        self._was_armed = armed
        if self.logger.due(float(snap.time_s)):
            self.logger.sample(snap, self._nav_state(snap))

    @staticmethod
    def _nav_state(snap: Any) -> int:
        main, sub = modes.px4_mode_of(snap.mode)
        return main * 10 + sub

    def _on_log_request_list(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        entries = self.store.entries()
        mav = ls.link.mav
        if not entries:
            ls.link.send(mav.log_entry_encode(0, 0, 0, 0, 0), to=addr)
            return
        last = entries[-1].id
        for e in entries:
            if msg.start <= e.id <= msg.end:
                ls.link.send(
                    mav.log_entry_encode(e.id, len(entries), last, e.time_utc_s, e.size_bytes),
                    to=addr,
                )

    def _on_log_request_data(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        entry = next((e for e in self.store.entries() if e.id == msg.id), None)
        if entry is None:
            self._status(mavlink.MAV_SEVERITY_WARNING, f"log {msg.id} does not exist")
            return
        if ls.transfer is not None and ls.transfer.entry.path == entry.path:
            data = ls.transfer.data
        else:
            data = entry.path.read_bytes()
        end = min(len(data), int(msg.ofs) + int(msg.count))
        ls.transfer = _Transfer(entry, data, int(msg.ofs), end, addr)
        if msg.ofs >= len(data):
            # Past the end: one empty chunk tells the client so.
            empty = [0] * LOG_DATA_CHUNK_BYTES
            ls.link.send(ls.link.mav.log_data_encode(entry.id, msg.ofs, 0, empty), to=addr)
            ls.transfer = None

    def _send_log_data(self, ls: _LinkState) -> None:
        now = time.monotonic()
        dt = now - ls.log_wall_s
        ls.log_wall_s = now
        tr = ls.transfer
        if tr is None:
            ls.log_tokens = 0.0
            return
        ls.log_tokens = min(
            ls.log_tokens + dt * LOG_DATA_BYTES_PER_S, LOG_DATA_MAX_BURST * LOG_DATA_CHUNK_BYTES
        )
        mav = ls.link.mav
        while tr.offset < tr.end and ls.log_tokens >= LOG_DATA_CHUNK_BYTES:
            chunk = tr.data[tr.offset : min(tr.offset + LOG_DATA_CHUNK_BYTES, tr.end)]
            payload = list(chunk) + [0] * (LOG_DATA_CHUNK_BYTES - len(chunk))
            ls.link.send(mav.log_data_encode(tr.entry.id, tr.offset, len(chunk), payload), to=tr.to)
            tr.offset += len(chunk)
            ls.log_tokens -= LOG_DATA_CHUNK_BYTES
        if tr.offset >= tr.end:
            ls.transfer = None

    def _on_log_request_end(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if self._for_us(msg):
            ls.transfer = None

    def _on_log_erase(self, ls: _LinkState, msg: Any, addr: Address) -> None:
        if not self._for_us(msg):
            return
        if self.sim.snapshot().armed:
            self._status(mavlink.MAV_SEVERITY_WARNING, "log erase refused: vehicle is armed")
            return
        for other in self._links:
            other.transfer = None
        n = self.store.erase()
        self._status(mavlink.MAV_SEVERITY_INFO, f"erased {n} onboard logs")


def _raw_payload(msg: Any) -> bytes:
    """The message's payload bytes as received, zero-padded back to full length (MAVLink 2
    truncates trailing zeros). Floats decoded by pymavlink lose signalling-NaN bit patterns,
    which bytewise-encoded int32 parameters can be."""
    buf = bytes(msg.get_msgbuf())
    header_len = 10 if buf[0] == 0xFD else 6
    payload = buf[header_len : header_len + buf[1]]
    full_len: int = msg.unpacker.size
    return payload.ljust(full_len, b"\0")



def _encode_version(text: str) -> int:
    """'1.2.3...' as major << 24 | minor << 16 | patch << 8 | 255 (release), PX4's encoding."""
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]] + [0, 0, 0]
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | 0xFF


def _package_version() -> str:
    try:
        from importlib.metadata import version

        return version("voliro-sim")
    except Exception:
        return "0"


_Handler = Any
_HANDLERS: dict[str, _Handler] = {
    "COMMAND_LONG": MavlinkEndpoint._on_command_long,
    "COMMAND_INT": MavlinkEndpoint._on_command_int,
    "SET_MODE": MavlinkEndpoint._on_set_mode,
    "SET_POSITION_TARGET_LOCAL_NED": MavlinkEndpoint._on_position_target,
    "SET_ATTITUDE_TARGET": MavlinkEndpoint._on_attitude_target,
    "PARAM_REQUEST_LIST": MavlinkEndpoint._on_param_request_list,
    "PARAM_REQUEST_READ": MavlinkEndpoint._on_param_request_read,
    "PARAM_SET": MavlinkEndpoint._on_param_set,
    "TIMESYNC": MavlinkEndpoint._on_timesync,
    "MISSION_REQUEST_LIST": MavlinkEndpoint._on_mission_request_list,
    "LOG_REQUEST_LIST": MavlinkEndpoint._on_log_request_list,
    "LOG_REQUEST_DATA": MavlinkEndpoint._on_log_request_data,
    "LOG_REQUEST_END": MavlinkEndpoint._on_log_request_end,
    "LOG_ERASE": MavlinkEndpoint._on_log_erase,
}
_COMMANDS: dict[int, _Handler] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: MavlinkEndpoint._cmd_arm_disarm,
    mavlink.MAV_CMD_NAV_TAKEOFF: MavlinkEndpoint._cmd_takeoff,
    mavlink.MAV_CMD_NAV_LAND: MavlinkEndpoint._cmd_land,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: MavlinkEndpoint._cmd_hold,
    mavlink.MAV_CMD_MISSION_START: MavlinkEndpoint._cmd_mission_start,
    mavlink.MAV_CMD_DO_SET_MODE: MavlinkEndpoint._cmd_set_mode,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: MavlinkEndpoint._cmd_set_message_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: MavlinkEndpoint._cmd_get_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: MavlinkEndpoint._cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: MavlinkEndpoint._cmd_autopilot_capabilities,
    mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION: MavlinkEndpoint._cmd_protocol_version,
}
