"""VehicleStateTracker: applies received MAVLink messages to one vehicle state.

The link calls ``apply(msg)`` from its receive thread for every message of the vehicle;
``snapshot()`` builds the typed ``VehicleState`` (pydantic) on demand for the API, the
WebSocket and the 3D view. ``apply`` only stores numbers (converted NED/FRD -> ENU/FLU by
``voliro_core.mavlink.frames``); the derived quantities (efficiency, tracking error, Euler angles)
are computed for ``snapshot``, at the rate someone reads them, not at the message rate.

Sources (docs/mavlink.md, docs/architecture.md "The MAVLink contract"):
    pose            LOCAL_POSITION_NED, ATTITUDE_QUATERNION (ATTITUDE if no quaternion)
    setpoint        POSITION_TARGET_LOCAL_NED + ATTITUDE_TARGET (what the vehicle tracks)
    rotors          ESC_STATUS (index 0, 4, 8): rpm, voltage, current; power = V * I
    tilt            DEBUG_FLOAT_ARRAY "TILT" (measured + commanded); without it (PX4) the
                    commanded tilt from ACTUATOR_OUTPUT_STATUS servo outputs through the
                    CA_SV_TL{n}_MINA/MAXA parameters (deg), measured tilt not reported;
                    which output is which, and its PWM range, from PWM_MAIN_FUNC/MIN/MAX
                    (``px4_outputs``), else the simulator's normalised layout
    wrench          DEBUG_FLOAT_ARRAY "WRENCH" (FRD); not reported by PX4
    battery         BATTERY_STATUS (SYS_STATUS as fallback)
    mode, armed     HEARTBEAT (PX4 custom mode), landed from EXTENDED_SYS_STATE
    home            HOME_POSITION (global origin of the local frame)
    global position GLOBAL_POSITION_INT (GNSS), east/north of home for the Live page's map
    boot time       time_boot_ms of the timed messages (and SYSTEM_TIME)
Vehicle restart: the boot clock going back by more than REBOOT_JUMP_MS, or (after the link
was lost) the first timed message older than the last one by more than REORDER_MARGIN_MS.
The setpoint the vehicle reported before is then forgotten (it would show the old setpoint's
tracking error on a landed vehicle) and the restart listeners are called
(``add_restart_listener``; the executor and the recorder).
Field decoding (units, "not provided" sentinels) is in ``state.decode``. The vehicle's
quantities are public attributes that only ``apply`` writes: readers treat them as read-only.

The typed view is built by ``state.snapshot``, the derived values (power, thrust, the live
efficiency eta_P and eta_f) by ``state.derived``.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from typing import Any

from voliro_core.mavlink import frames
from voliro_core.mavlink.params import decode_param_value
from voliro_core.model import N_ARMS, N_ROTORS, VehicleModel
from voliro_core.so3 import quat_from_euler_zyx

from voliro_gcs.state import decode, derived
from voliro_gcs.state.clock import VehicleClock
from voliro_gcs.state.messages import VehicleMessages
from voliro_gcs.state.models import ExecutorStatus, LinkStateName, RecordingState, VehicleState
from voliro_gcs.state.px4_outputs import Px4OutputMap
from voliro_gcs.state.snapshot import build_snapshot

MAV_LANDED_STATE_ON_GROUND = 1
TILT_ARRAY = ("TILT", 1)
WRENCH_ARRAY = ("WRENCH", 2)
REBOOT_JUMP_MS = 5000
# After a link loss: a reordered datagram is older by milliseconds, a restarted vehicle's clock
# by at least its time to boot.
REORDER_MARGIN_MS = 500
log = logging.getLogger(__name__)


class VehicleStateTracker:
    """Mutable vehicle state fed by MAVLink messages; ``snapshot()`` gives the typed view.

    ``recording`` and ``executor`` are set by the recorder and the trajectory executor; the
    link sets the ``link_*`` fields. Everything else comes from ``apply``.
    """

    def __init__(self, model: VehicleModel, url: str = "") -> None:
        self.model = model
        self._lock = threading.Lock()
        self._lost_seen = False  # the link was lost since the last timed message
        self._restart_listeners: list[Callable[[], None]] = []
        self.restarts = 0  # vehicle restarts detected
        self.link_state = "waiting"
        self.link_url = url
        self.last_heartbeat_monotonic_s: float | None = None
        self.recording = RecordingState()
        self.executor = ExecutorStatus()
        self.rejected_messages: dict[str, int] = {}  # per message type, over the link's life
        # the vehicle's text messages, kept over resets (the console shows what was said)
        self.messages = VehicleMessages()
        self.clock = VehicleClock()
        self.reset()

    def reset(self) -> None:
        """Forget everything the vehicle reported (a different vehicle may answer next)."""
        with getattr(self, "_lock", threading.Lock()):
            self.autopilot: str | None = None
            self.custom_mode: int | None = None
            self.mode: str | None = None
            self.armed = False
            self.landed: bool | None = None
            self.boot_time_ms = 0
            self.position_m: tuple[float, float, float] | None = None
            self.velocity_m_s: tuple[float, float, float] | None = None
            self.quat_wxyz: tuple[float, float, float, float] | None = None
            self.angular_velocity_rad_s: tuple[float, float, float] | None = None
            self._have_attitude_quaternion = False
            self.sp_position_m: tuple[float, float, float] | None = None
            self.sp_velocity_m_s: tuple[float, float, float] | None = None
            self.sp_quat_wxyz: tuple[float, float, float, float] | None = None
            # time_boot_ms of the message that set each part of pose and setpoint: the streams
            # have different phases, and the report pairs pose and setpoint by these times.
            self.position_time_ms: int | None = None
            self.attitude_time_ms: int | None = None
            self.sp_position_time_ms: int | None = None
            self.sp_attitude_time_ms: int | None = None
            self.home: decode.HomePosition | None = None
            self.global_position: decode.GlobalPosition | None = None
            self.battery_voltage_v: float | None = None
            self.battery_current_a: float | None = None
            self.battery_remaining: float | None = None
            self.battery_energy_used_j: float | None = None
            self._have_battery_status = False
            self.rotor_rpm: list[float | None] = [None] * N_ROTORS
            self.rotor_voltage_v: list[float | None] = [None] * N_ROTORS
            self.rotor_current_a: list[float | None] = [None] * N_ROTORS
            self.rotor_output: list[float | None] = [None] * N_ROTORS
            self.tilt_cmd_rad: list[float | None] = [None] * N_ARMS
            self.tilt_meas_rad: list[float | None] = [None] * N_ARMS
            self._have_tilt_array = False
            self.px4_outputs = Px4OutputMap()
            self.wrench_desired_b: tuple[float, ...] | None = None
            self.wrench_achieved_b: tuple[float, ...] | None = None
            self.messages_applied = 0
            self.clock.reset()
            self._stale_streams: set[str] = set()
            self.last_message_rejected = False

    def replace_vehicle(self) -> None:
        """Another sender is the vehicle now (re-selected after a loss: the vehicle restarted
        as a new process on a new port, or a different one): forget what the old one reported
        and tell the restart listeners, as for a restart seen in the boot clock."""
        self.reset()
        self.restarts += 1
        for callback in list(self._restart_listeners):
            callback()

    @property
    def link_state(self) -> LinkStateName:
        return self._link_state

    @link_state.setter
    def link_state(self, value: LinkStateName) -> None:
        if value == "lost":
            self._lost_seen = True
        self._link_state = value

    def add_restart_listener(self, callback: Callable[[], None]) -> None:
        """``callback()`` when a vehicle restart is detected (in the thread that applied the
        message, after the state forgot the old setpoint; outside the state's lock)."""
        self._restart_listeners.append(callback)

    def _forget_setpoint(self) -> None:
        self.sp_position_m = self.sp_velocity_m_s = None
        self.sp_quat_wxyz = None
        self.sp_position_time_ms = self.sp_attitude_time_ms = None

    @property
    def has_attitude_quaternion(self) -> bool:
        """ATTITUDE_QUATERNION seen: the attitude comes from it, ATTITUDE is ignored."""
        return self._have_attitude_quaternion

    @property
    def has_battery_status(self) -> bool:
        """BATTERY_STATUS seen: the battery comes from it, SYS_STATUS is ignored."""
        return self._have_battery_status

    @property
    def has_tilt_array(self) -> bool:
        """DEBUG_FLOAT_ARRAY "TILT" seen: tilt angles from it, not from servo outputs."""
        return self._have_tilt_array

    # ------------------------------------------------------------------ ingest
    def apply(self, msg: Any) -> None:
        """Apply one message of the vehicle (any type; unknown types are ignored).

        A message whose numbers cannot be measurements (``decode.implausible``: NaN, inf,
        out of range) is rejected whole and counted; what it would have set keeps its last
        good value and is listed in ``VehicleState.stale`` until a good one arrives.
        """
        msg_type = msg.get_type()
        handler = _HANDLERS.get(msg_type)
        self.last_message_rejected = False
        self.messages.tick(self.boot_time_ms)  # chunked texts that timed out
        if handler is not None:
            why = decode.implausible(msg_type, msg)
            # read by the listeners after us in the receive thread (the recorder's typed topics)
            self.last_message_rejected = why is not None
            restarts = self.restarts
            with self._lock:
                stream = decode.stream_of(msg_type, msg)
                if why is not None:
                    self._reject(msg_type, stream, why)
                    return
                self._stale_streams.discard(stream)
                handler(self, msg)
                self.messages_applied += 1
            if self.restarts != restarts:
                for callback in list(self._restart_listeners):
                    callback()

    def _reject(self, msg_type: str, stream: str, why: str) -> None:
        n = self.rejected_messages.get(msg_type, 0) + 1
        self.rejected_messages[msg_type] = n
        if not (msg_type == "ATTITUDE" and self._have_attitude_quaternion):  # ATTITUDE unused
            self._stale_streams.add(stream)
        if n & (n - 1) == 0:  # the 1st, 2nd, 4th, 8th, ...: visible, never a flood
            log.warning("rejected %s #%d from the vehicle: %s", msg_type, n, why)

    def _time_ms(self, t_ms: int) -> None:
        # Monotonic across slightly reordered streams; a jump back by more than
        # REBOOT_JUMP_MS (or REORDER_MARGIN_MS, first message after a loss) means the vehicle
        # restarted, and its clock starts again.
        # After a loss the rule stays armed until the clock moves on: a straggler from before
        # the loss (within the margin) neither is a restart nor hides the one that follows.
        margin = REORDER_MARGIN_MS if self._lost_seen else REBOOT_JUMP_MS
        if t_ms + margin < self.boot_time_ms:
            self._lost_seen = False
            self.restarts += 1
            self._forget_setpoint()
            self.boot_time_ms = t_ms
            self.clock.reset()
        elif t_ms > self.boot_time_ms:
            self._lost_seen = False
            self.boot_time_ms = t_ms
            self.clock.on_boot_time(t_ms)

    def _system_time(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)

    def _heartbeat(self, m: Any) -> None:
        was_armed = self.armed
        self.autopilot, self.armed, self.custom_mode, self.mode = decode.heartbeat(m)
        self.clock.on_armed(self.armed, was_armed, self.boot_time_ms)

    def _statustext(self, m: Any) -> None:
        self.messages.on_statustext(m, self.boot_time_ms)

    def _home_position(self, m: Any) -> None:
        self.home = decode.home_position(m)

    def _global_position(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        self.global_position = decode.global_position(m)

    def _local_position(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        self.position_time_ms = int(m.time_boot_ms)
        self.position_m = frames.ned_to_enu((m.x, m.y, m.z))
        self.velocity_m_s = frames.ned_to_enu((m.vx, m.vy, m.vz))

    def _attitude_quaternion(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        self._have_attitude_quaternion = True
        self.attitude_time_ms = int(m.time_boot_ms)
        self.quat_wxyz = frames.quat_ned_frd_to_enu_flu((m.q1, m.q2, m.q3, m.q4))
        self.angular_velocity_rad_s = frames.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed))

    def _attitude(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        if self._have_attitude_quaternion:
            return
        self.attitude_time_ms = int(m.time_boot_ms)
        q_ned_frd = quat_from_euler_zyx(m.roll, m.pitch, m.yaw)
        self.quat_wxyz = frames.quat_ned_frd_to_enu_flu(q_ned_frd)
        self.angular_velocity_rad_s = frames.frd_to_flu((m.rollspeed, m.pitchspeed, m.yawspeed))

    def _position_target(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        mask = m.type_mask
        if not mask & 0b111:  # position used
            self.sp_position_m = frames.ned_to_enu((m.x, m.y, m.z))
            self.sp_position_time_ms = int(m.time_boot_ms)
        self.sp_velocity_m_s = (
            frames.ned_to_enu((m.vx, m.vy, m.vz)) if not mask & 0b111000 else (0.0, 0.0, 0.0)
        )

    def _attitude_target(self, m: Any) -> None:
        self._time_ms(m.time_boot_ms)
        if not m.type_mask & 128:  # ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
            self.sp_quat_wxyz = frames.quat_ned_frd_to_enu_flu(m.q)
            self.sp_attitude_time_ms = int(m.time_boot_ms)

    def _sys_status(self, m: Any) -> None:
        if self._have_battery_status:
            return
        reading = decode.battery_of_sys_status(m)
        self.battery_voltage_v, self.battery_current_a, self.battery_remaining, _ = reading

    def _battery_status(self, m: Any) -> None:
        if m.id != 0:
            return
        self._have_battery_status = True
        b = decode.battery_of_battery_status(m)
        self.battery_voltage_v, self.battery_current_a = b.voltage_v, b.current_a
        self.battery_remaining, self.battery_energy_used_j = b.remaining, b.energy_used_j

    def _extended_sys_state(self, m: Any) -> None:
        if m.landed_state:  # 0 = MAV_LANDED_STATE_UNDEFINED
            self.landed = m.landed_state == MAV_LANDED_STATE_ON_GROUND

    def _esc_status(self, m: Any) -> None:
        base = m.index
        for k in range(4):
            j = base + k
            if j < N_ROTORS:
                self.rotor_rpm[j] = float(m.rpm[k])
                self.rotor_voltage_v[j] = float(m.voltage[k])
                self.rotor_current_a[j] = float(m.current[k])

    def _actuator_output_status(self, m: Any) -> None:
        out = m.actuator
        active = min(m.active, len(out))
        if self.px4_outputs.configured:
            # PX4: driver values (PWM us) through the output functions and ranges
            rotors, servos = self.px4_outputs.interpret(list(out), active)
        else:  # no output functions (the simulator): its normalised layout
            rotors, servos = decode.normalised_outputs(out, active)
        self.rotor_output = rotors
        if self._have_tilt_array:
            return
        for i, position in enumerate(servos):
            tilt = None if position is None else self.px4_outputs.tilt_rad(i, position)
            if tilt is not None:
                self.tilt_cmd_rad[i] = tilt

    def _debug_float_array(self, m: Any) -> None:
        self._time_us(m.time_usec)
        key = (m.name, m.array_id)
        d = m.data
        if key == TILT_ARRAY:
            self._have_tilt_array = True
            self.tilt_meas_rad = [float(x) for x in d[0:N_ARMS]]
            self.tilt_cmd_rad = [float(x) for x in d[N_ARMS : 2 * N_ARMS]]
        elif key == WRENCH_ARRAY:
            self.wrench_desired_b = frames.wrench_frd_to_flu(d[0:6])
            self.wrench_achieved_b = frames.wrench_frd_to_flu(d[6:12])

    def _time_us(self, t_us: int) -> None:
        # time_usec may be UNIX time on some senders; only boot-time magnitudes count.
        if 0 < t_us < 10**12:
            self._time_ms(t_us // 1000)

    def _param_value(self, m: Any) -> None:
        casts = self.autopilot == "ArduPilot"
        value = decode_param_value(m.param_value, int(m.param_type), casts=casts)
        self.px4_outputs.apply_param(m.param_id, value)

    # ------------------------------------------------------------------ derived values
    def rotor_power_w(self) -> list[float | None]:
        """Each rotor's V * I (``state.derived``)."""
        return derived.rotor_power_w(self)

    def total_power_w(self) -> float | None:
        """The rotors' summed power, else the battery's (``state.derived``)."""
        return derived.total_power_w(self)

    def rotor_thrust_n(self) -> list[float] | None:
        """Per-rotor thrust from rpm or rotor output (``state.derived``)."""
        return derived.rotor_thrust_n(self)

    # ------------------------------------------------------------------ typed view
    def snapshot(self, now_monotonic_s: float | None = None) -> VehicleState:
        """The current ``VehicleState``; ``now_monotonic_s`` for the heartbeat age."""
        with self._lock:
            return build_snapshot(self, now_monotonic_s)

    @property
    def stale_streams(self) -> frozenset[str]:
        """The streams (``decode.stream_of``) whose last message was rejected."""
        return frozenset(self._stale_streams)


_HANDLERS: dict[str, Any] = {
    "HEARTBEAT": VehicleStateTracker._heartbeat,
    "HOME_POSITION": VehicleStateTracker._home_position,
    "LOCAL_POSITION_NED": VehicleStateTracker._local_position,
    "GLOBAL_POSITION_INT": VehicleStateTracker._global_position,
    "ATTITUDE_QUATERNION": VehicleStateTracker._attitude_quaternion,
    "ATTITUDE": VehicleStateTracker._attitude,
    "POSITION_TARGET_LOCAL_NED": VehicleStateTracker._position_target,
    "ATTITUDE_TARGET": VehicleStateTracker._attitude_target,
    "SYS_STATUS": VehicleStateTracker._sys_status,
    "BATTERY_STATUS": VehicleStateTracker._battery_status,
    "EXTENDED_SYS_STATE": VehicleStateTracker._extended_sys_state,
    "ESC_STATUS": VehicleStateTracker._esc_status,
    "ACTUATOR_OUTPUT_STATUS": VehicleStateTracker._actuator_output_status,
    "DEBUG_FLOAT_ARRAY": VehicleStateTracker._debug_float_array,
    "PARAM_VALUE": VehicleStateTracker._param_value,
    "SYSTEM_TIME": VehicleStateTracker._system_time,
    "STATUSTEXT": VehicleStateTracker._statustext,
}
