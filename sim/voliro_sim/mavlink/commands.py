"""The endpoint's commands, as PX4's ``mavlink_receiver`` handles them: COMMAND_LONG and
COMMAND_INT (arming, take-off, land, hold, mission start, PX4 custom modes, message
intervals, message requests) and the legacy SET_MODE message.

Every command gets one COMMAND_ACK to its sender; a refusal also says why in a STATUSTEXT,
and the simulator's own texts (its refusal reason among them) go out before the ACK, so a
client that waits for the ACK has read the reason. Details: docs/mavlink.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from voliro_core.mavlink import px4
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.px4 import FORCE_ARM_DISARM_MAGIC, AutoSubMode, MainMode

from voliro_sim.flight import CommandResult, FlightMode
from voliro_sim.mavlink import health, telemetry
from voliro_sim.mavlink.link import SYSTEM_ID, Address, Handler, UdpLink, addressed_to_us
from voliro_sim.mavlink.mission_items import local_of_global

if TYPE_CHECKING:
    from voliro_sim.mavlink.endpoint import MavlinkEndpoint

# PX4 version whose behaviour this endpoint follows, reported in AUTOPILOT_VERSION so that
# ground stations enable their PX4 code paths (encoded major<<24 | minor<<16 | patch<<8 | type).
PX4_COMPAT_VERSION = (1 << 24) | (15 << 16) | (0 << 8) | 255
# The bits PX4's Mavlink::send_autopilot_capabilities sets, but SET_ACTUATOR_TARGET (no
# SET_ACTUATOR_CONTROL_TARGET here; PX4 keeps the bit although it dropped the handler).
CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_FTP
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
)
# COMMAND_INT frames whose z is relative to home (NAV_TAKEOFF's altitude).
_RELATIVE_FRAMES = (
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_LOCAL_NED,
)

# A command handler: (link, sender, param1..7, COMMAND_INT frame or None) -> MAV_RESULT.
_Command = Callable[["CommandService", UdpLink, Address, list[float], "int | None"], int]


class CommandService:
    """COMMAND_LONG / COMMAND_INT / SET_MODE of both links, translated to Simulator commands.

    Takes the endpoint it serves (as PX4's handlers take their ``Mavlink`` instance): commands
    reach into its simulator, its status texts and its stream table.
    """

    def __init__(self, endpoint: MavlinkEndpoint) -> None:
        self._ep = endpoint

    def handlers(self) -> dict[str, Handler]:
        return {
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "SET_MODE": self._on_set_mode,
        }

    # ------------------------------------------------------------------ messages
    def _on_command_long(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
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
        self._command(link, addr, msg, int(msg.command), params, frame=None)

    def _on_command_int(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if not addressed_to_us(msg):
            return
        params = [msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z]
        self._command(link, addr, msg, int(msg.command), params, frame=int(msg.frame))

    def _on_set_mode(self, link: UdpLink, msg: Any, addr: Address) -> None:
        if msg.target_system not in (0, SYSTEM_ID):
            return
        if not msg.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            self._deny("set mode: only PX4 custom modes (base mode CUSTOM_MODE_ENABLED)")
            return
        self._switch_mode(*px4.decode_custom_mode(int(msg.custom_mode)))

    def _command(
        self,
        link: UdpLink,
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
                result = handler(self, link, addr, p, frame)
            except Exception as exc:
                self._ep.status(mavlink.MAV_SEVERITY_ERROR, f"command {command} failed: {exc}")
                result = mavlink.MAV_RESULT_FAILED
        ack = link.mav.command_ack_encode(
            command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        link.send(ack, to=addr)

    # ------------------------------------------------------------------ results
    def _result(self, r: CommandResult, severity: int = mavlink.MAV_SEVERITY_WARNING) -> int:
        # The simulator's own texts (its refusal reason among them) go out before the ACK.
        said = self._ep.flush_sim_texts()
        if r.accepted:
            return int(mavlink.MAV_RESULT_ACCEPTED)
        reason = r.reason or "command denied"
        if reason not in said:
            self._ep.status(severity, reason)
        return int(mavlink.MAV_RESULT_DENIED)

    def _deny(self, reason: str) -> int:
        self._ep.status(mavlink.MAV_SEVERITY_WARNING, reason)
        return int(mavlink.MAV_RESULT_DENIED)

    # ------------------------------------------------------------------ flight commands
    def _cmd_arm_disarm(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        sim = self._ep.sim
        force = p[1] == FORCE_ARM_DISARM_MAGIC
        if p[0] == 1.0:
            # PX4's health checks refuse arming with a sensor without data (health.py).
            errors = health.health_report(sim.snapshot(), self._ep.failures, sim.params)
            if errors.arming_errors:
                self._ep.status(mavlink.MAV_SEVERITY_CRITICAL, errors.arming_errors[0])
                return int(mavlink.MAV_RESULT_DENIED)
            # Force-arming is accepted as a normal arm: the simulator keeps its checks.
            return self._result(sim.arm(), mavlink.MAV_SEVERITY_CRITICAL)
        if p[0] == 0.0:
            return self._result(sim.disarm(force=force), mavlink.MAV_SEVERITY_CRITICAL)
        return self._deny(f"arm/disarm: param1 must be 0 or 1, got {p[0]!r}")

    def _cmd_takeoff(self, link: UdpLink, addr: Address, p: list[float], frame: int | None) -> int:
        alt = p[6]
        altitude_m: float | None = None
        if math.isfinite(alt):
            # PX4: param7 is AMSL for COMMAND_LONG; COMMAND_INT says so by its frame.
            relative = frame in _RELATIVE_FRAMES
            altitude_m = alt if relative else alt - self._ep.config.home.alt_amsl_m
            # PX4's navigator raises a target below the minimum clearance to MIS_TAKEOFF_ALT
            # and says so (MAVProxy's `takeoff 2` sends 2 m AMSL, far below home). Here only a
            # target below MIS_TAKEOFF_ALT's range is raised: an indoor arena flies lower
            # hovers on purpose (docs/mavlink.md).
            if altitude_m < self._ep.sim.params.spec("MIS_TAKEOFF_ALT").min:
                minimum_m = float(self._ep.sim.params.get("MIS_TAKEOFF_ALT"))
                self._ep.status(
                    mavlink.MAV_SEVERITY_CRITICAL,
                    f"Using minimum takeoff altitude: {minimum_m:.2f} m",
                )
                altitude_m = None
        return self._result(self._ep.sim.takeoff(altitude_m), mavlink.MAV_SEVERITY_CRITICAL)

    def _cmd_land(self, link: UdpLink, addr: Address, p: list[float], frame: int | None) -> int:
        return self._result(self._ep.sim.land())

    def _cmd_hold(self, link: UdpLink, addr: Address, p: list[float], frame: int | None) -> int:
        return self._result(self._ep.sim.hold())

    def _cmd_mission_start(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        sim = self._ep.sim
        count = sim.mission_progress().count
        if count and math.isfinite(p[0]) and 0 < int(p[0]) < count:
            sim.set_mission_current(int(p[0]))  # param1: the first item to fly
        return self._start_mission()

    def _start_mission(self) -> int:
        # The uploaded mission; without one, the built-in trajectory (VoliroX: PX4 refuses).
        if self._ep.sim.mission_progress().count == 0:
            return self._start_playback()
        return self._result(self._ep.sim.set_mode(FlightMode.MISSION))

    def _cmd_rtl(self, link: UdpLink, addr: Address, p: list[float], frame: int | None) -> int:
        return self._result(self._ep.sim.return_to_launch())

    def _cmd_set_mission_current(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        if not math.isfinite(p[0]):
            return self._deny("set mission current: param1 must be an item index")
        return self._result(self._ep.sim.set_mission_current(int(p[0])))

    def _cmd_reposition(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        """DO_REPOSITION (MAVSDK goto_location): lat/lon (COMMAND_INT degE7, COMMAND_LONG deg;
        unset keeps the position), altitude AMSL unless the frame is relative, yaw param4 rad
        (NaN: face the point); flies there in HOLD."""
        lat, lon, alt = p[4], p[5], p[6]
        if frame is not None:
            lat, lon = (math.nan, math.nan) if lat == 0 and lon == 0 else (lat * 1e-7,
                                                                            lon * 1e-7)
        relative = frame in _RELATIVE_FRAMES
        target = local_of_global(self._ep.config.home, lat, lon, alt, relative)
        # param4 in radians, as PX4's navigator reads it (and MAVSDK sends it).
        yaw = math.pi / 2 - p[3] if math.isfinite(p[3]) else math.nan
        return self._result(self._ep.sim.goto(target, yaw))

    def _start_playback(self) -> int:
        # The flight software flies the built-in chosen by VX_TRAJ (and refuses with a reason).
        return self._result(self._ep.sim.set_mode(FlightMode.PLAYBACK))

    def _cmd_set_mode(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        base = p[0]
        if not math.isfinite(base) or not int(base) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return self._deny("set mode: only PX4 custom modes (base mode CUSTOM_MODE_ENABLED)")
        if not (math.isfinite(p[1]) and math.isfinite(p[2])):
            return self._deny("set mode: main/sub mode must be finite")
        return self._switch_mode(int(p[1]), int(p[2]))

    def _switch_mode(self, main: int, sub: int) -> int:
        sim = self._ep.sim
        if main == MainMode.OFFBOARD:
            # The flight software refuses unless setpoints are streaming (PX4's offboard signal).
            return self._result(sim.set_mode(FlightMode.OFFBOARD))
        if main == MainMode.AUTO:
            if sub == AutoSubMode.LOITER:
                return self._result(sim.hold())
            if sub == AutoSubMode.TAKEOFF:
                return self._result(sim.takeoff(None))
            if sub == AutoSubMode.LAND:
                return self._result(sim.land())
            if sub == AutoSubMode.MISSION:
                return self._start_mission()
            if sub == AutoSubMode.RTL:
                return self._result(sim.return_to_launch())
            if sub == AutoSubMode.EXTERNAL1:
                return self._start_playback()
        return self._deny(f"mode {px4.mode_name(main, sub)} is not available on VoliroX")

    # ------------------------------------------------------------------ streams, requests
    def _cmd_set_message_interval(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        if not (math.isfinite(p[0]) and math.isfinite(p[1])):
            return self._deny("set message interval: params must be finite")
        mid = int(p[0])
        if mid not in telemetry.STREAMS:
            return self._deny(f"set message interval: message {mid} is not streamed")
        self._ep.set_stream_interval(link, mid, p[1])
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_get_message_interval(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        mid = int(p[0]) if math.isfinite(p[0]) else -1
        # 0: not available
        interval_us = self._ep.stream_interval_us(link, mid) if mid in telemetry.STREAMS else 0
        link.send(link.mav.message_interval_encode(max(mid, 0), interval_us), to=addr)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_request_message(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        if not math.isfinite(p[0]):
            return self._deny("request message: param1 must be a message id")
        return self._send_requested(link, addr, int(p[0]))

    def _send_requested(self, link: UdpLink, addr: Address, mid: int) -> int:
        mav = link.mav
        if mid == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            link.send(self._autopilot_version(mav), to=addr)
        elif mid == mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION:
            link.send(mav.protocol_version_encode(200, 100, 200, [0] * 8, [0] * 8), to=addr)
        elif mid == mavlink.MAVLINK_MSG_ID_COMPONENT_METADATA:
            meta = self._ep.component_metadata
            if meta is None:  # no file system root, no file to point at: as if unknown
                return int(mavlink.MAV_RESULT_UNSUPPORTED)
            boot_ms = int(self._ep.sim.snapshot().boot_time_us) // 1000
            link.send(
                mav.component_metadata_encode(boot_ms, meta.general_crc, meta.uri.encode()),
                to=addr,
            )
        elif mid in telemetry.STREAMS:
            self._ep.send_stream(link, mid, addr)
        else:
            return int(mavlink.MAV_RESULT_UNSUPPORTED)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_inject_failure(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        # PX4 mavlink_receiver: DENIED unless SYS_FAILURE_EN (no text; we also say why).
        if not int(self._ep.sim.params.get("SYS_FAILURE_EN")):
            return self._deny("Failure injection disabled (SYS_FAILURE_EN 0)")
        if not all(math.isfinite(v) and v >= 0.0 for v in p[:3]):
            return self._deny("inject failure: unit, type and instance must be finite and >= 0")
        unit, failure_type, instance = (int(v + 0.5) for v in p[:3])  # PX4 rounds the same
        return self._ep.failures.inject(unit, failure_type, instance, self._ep.sim.time_s)

    def _cmd_autopilot_capabilities(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        link.send(self._autopilot_version(link.mav), to=addr)
        return int(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_protocol_version(
        self, link: UdpLink, addr: Address, p: list[float], frame: int | None
    ) -> int:
        return self._send_requested(link, addr, mavlink.MAVLINK_MSG_ID_PROTOCOL_VERSION)

    def _autopilot_version(self, mav: Any) -> Any:
        # flight_sw_version: the PX4 release whose behaviour is followed; the simulator's own
        # version goes in middleware_sw_version (same encoding).
        return mav.autopilot_version_encode(
            CAPABILITIES,
            PX4_COMPAT_VERSION,
            _encode_version(self._ep.ver_sw),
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


def _encode_version(text: str) -> int:
    """'1.2.3...' as major << 24 | minor << 16 | patch << 8 | 255 (release), PX4's encoding."""
    parts = [int(p) if p.isdigit() else 0 for p in text.split(".")[:3]] + [0, 0, 0]
    return (parts[0] & 0xFF) << 24 | (parts[1] & 0xFF) << 16 | (parts[2] & 0xFF) << 8 | 0xFF


_COMMANDS: dict[int, _Command] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: CommandService._cmd_arm_disarm,
    mavlink.MAV_CMD_NAV_TAKEOFF: CommandService._cmd_takeoff,
    mavlink.MAV_CMD_NAV_LAND: CommandService._cmd_land,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: CommandService._cmd_hold,
    mavlink.MAV_CMD_MISSION_START: CommandService._cmd_mission_start,
    mavlink.MAV_CMD_DO_SET_MODE: CommandService._cmd_set_mode,
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: CommandService._cmd_rtl,
    mavlink.MAV_CMD_DO_SET_MISSION_CURRENT: CommandService._cmd_set_mission_current,
    mavlink.MAV_CMD_DO_REPOSITION: CommandService._cmd_reposition,
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: CommandService._cmd_set_message_interval,
    mavlink.MAV_CMD_GET_MESSAGE_INTERVAL: CommandService._cmd_get_message_interval,
    mavlink.MAV_CMD_REQUEST_MESSAGE: CommandService._cmd_request_message,
    mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: CommandService._cmd_autopilot_capabilities,
    mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION: CommandService._cmd_protocol_version,
    mavlink.MAV_CMD_INJECT_FAILURE: CommandService._cmd_inject_failure,
}
