"""PX4-like MAVLink peers for tests and benchmarks, over real UDP or without sockets.

``FakeVehicle`` is a test peer, not a code path of the product: a thread with a UDP socket that
speaks real MAVLink 2 (the dialect both ends use) to a ground-station link listening on
``gcs_port`` on 127.0.0.1. It streams what PX4/voliro-sim stream (optionally without the
TILT/WRENCH arrays, like a real PX4), answers COMMAND_LONG, the PARAM protocol and the log
protocol, and can go silent (``pause()``) to simulate link loss.

``PacedPoseVehicle`` is the latency benchmark's clock: pose only, each message sent exactly on
the millisecond its time_boot_ms names, so receipt minus vehicle time is the latency.

``SyntheticFeed`` packs real MAVLink messages and feeds them, parsed, through a state tracker
and a recorder with a controlled clock (the recording path without sockets).
"""

from __future__ import annotations

import math
import socket
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from voliro_core.mavlink import frames
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    encode_param_value,
)
from voliro_core.mavlink.px4 import (
    MAV_AUTOPILOT_PX4,
    MAV_TYPE_DODECAROTOR,
    AutoSubMode,
    MainMode,
    encode_custom_mode,
)
from voliro_core.mavlink.signing import enable_signing
from voliro_gcs.link.dialect import DIALECT, make_mav

mavlink: Any = DIALECT

HOLD_CUSTOM_MODE = encode_custom_mode(MainMode.AUTO, AutoSubMode.LOITER)
ARMED_FLAG = 128
CUSTOM_MODE_FLAG = 1


@dataclass
class FakeParams:
    """The peer's parameters as on the wire: name -> (PARAM_VALUE float, MAV_PARAM_TYPE)."""

    values: dict[str, tuple[float, int]] = field(default_factory=dict)

    def set_float(self, name: str, value: float) -> None:
        self.values[name] = (value, MAV_PARAM_TYPE_REAL32)

    def set_int(self, name: str, value: int) -> None:
        """An INT32 parameter, its float encoded bytewise as PX4 does."""
        self.values[name] = (encode_param_value(value, MAV_PARAM_TYPE_INT32), MAV_PARAM_TYPE_INT32)

    @classmethod
    def default(cls) -> FakeParams:
        p = cls()
        p.set_float("MPC_XY_VEL_MAX", 12.0)
        p.set_float("COM_OF_LOSS_T", 1.0)
        p.set_int("VX_TRAJ", 2)
        for n in range(6):
            p.set_float(f"CA_SV_TL{n}_MINA", -180.0)
            p.set_float(f"CA_SV_TL{n}_MAXA", 180.0)
        return p


class FakeVehicle:
    """A PX4-like MAVLink peer sending to ``gcs_port`` on 127.0.0.1 (see module docstring)."""

    def __init__(
        self,
        gcs_port: int,
        *,
        with_debug_arrays: bool = True,
        with_esc: bool = True,
        rate_hz: float = 50.0,
        system_id: int = 1,
        log_sizes: tuple[int, ...] = (1000,),
        drop_log_chunks: frozenset[int] = frozenset(),
        log_chunk_period_s: float = 0.0,
        pwm_outputs: bool = False,
        signing_key: bytes | None = None,
        clock_rate: float = 1.0,
    ) -> None:
        self.gcs = ("127.0.0.1", gcs_port)
        # vehicle seconds per wall second: < 1 is a simulator falling behind real time
        self.clock_rate = clock_rate
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.005)
        self.mav = make_mav(self, system_id, 1)
        if signing_key is not None:  # MAVLink 2 signing both ways, as a signed PX4
            enable_signing(self.mav, signing_key)
        self.with_debug_arrays = with_debug_arrays
        self.with_esc = with_esc
        self.rate_hz = rate_hz
        self.params = FakeParams.default()
        # pwm_outputs: ACTUATOR_OUTPUT_STATUS in microseconds as a Pixhawk's PWM_MAIN group
        # writes them, servos 1..6 on outputs 1..6 (output 2 reversed), motors 1..10 on 7..16
        self.pwm_outputs = pwm_outputs
        if pwm_outputs:
            for k in range(1, 17):
                function = 200 + k if k <= 6 else 100 + k - 6
                self.params.set_int(f"PWM_MAIN_FUNC{k}", function)
                self.params.set_int(f"PWM_MAIN_MIN{k}", 1000 if k <= 6 else 1100)
                self.params.set_int(f"PWM_MAIN_MAX{k}", 2000 if k <= 6 else 1900)
            self.params.set_int("PWM_MAIN_REV", 0b10)
            self.params.set_float("THR_MDL_FAC", 0.3)
        self.armed = False
        self.custom_mode = HOLD_CUSTOM_MODE
        self.refuse_arm_reason: str | None = None
        # PARAM_SET refusals as PX4 words long ones: chunked STATUSTEXT, value kept.
        self.refuse_params: dict[str, str] = {}
        self.ack_commands = True
        self.paused = threading.Event()
        self.received: list[Any] = []
        self.sent_counts: dict[str, int] = {}
        self.log_data = {
            i: bytes((i * 7 + k) % 251 for k in range(size)) for i, size in enumerate(log_sizes)
        }
        self.drop_log_chunks = set(drop_log_chunks)  # chunk indices dropped once
        self.log_chunk_period_s = log_chunk_period_s  # > 0: LOG_DATA paced like a slow radio
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        # Known pose, velocity, setpoint and actuators (NED/FRD on the wire).
        self.pos_ned = (1.0, 2.0, -1.5)
        self.vel_ned = (0.1, 0.2, -0.3)
        self.q_ned_frd = (1.0, 0.0, 0.0, 0.0)
        self.sp_pos_ned = (1.1, 2.0, -1.5)
        self.tilt_meas = [0.1 * (i + 1) for i in range(6)]
        self.tilt_cmd = [0.1 * (i + 1) + 0.01 for i in range(6)]
        self.wrench_des_frd = [1.0, 2.0, -39.24, 0.1, 0.2, 0.3]
        self.wrench_ach_frd = [1.1, 2.1, -39.0, 0.1, 0.2, 0.3]
        self.rpm = [5000 + 10 * j for j in range(12)]
        self.esc_voltage = 24.0
        self.esc_current = 1.5

    @property
    def address(self) -> tuple[str, int]:
        """The peer's source address, as the ground station sees it."""
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    # the pymavlink encoder writes through this
    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, self.gcs)

    def send(self, msg: Any) -> None:
        self.mav.send(msg)
        name = msg.get_type()
        self.sent_counts[name] = self.sent_counts.get(name, 0) + 1

    def start(self) -> FakeVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def pause(self) -> None:
        self.paused.set()

    def resume(self) -> None:
        self.paused.clear()

    def boot_ms(self) -> int:
        return int((time.monotonic() - self.t0) * 1000 * self.clock_rate)

    # ------------------------------------------------------------------ loop
    def _run(self) -> None:
        period = 1.0 / self.rate_hz
        next_stream = 0.0
        next_hb = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if not self.paused.is_set():
                if now >= next_hb:
                    self._heartbeat()
                    next_hb = now + 0.2
                if now >= next_stream:
                    self._stream()
                    next_stream = now + period
            try:
                data = self.sock.recv(65535)
            except (TimeoutError, BlockingIOError):
                continue
            except OSError:
                return
            for msg in self.mav.parse_buffer(data) or []:
                self.received.append(msg)
                if not self.paused.is_set():
                    self._answer(msg)

    def _heartbeat(self) -> None:
        base = CUSTOM_MODE_FLAG | (ARMED_FLAG if self.armed else 0)
        self.send(
            mavlink.MAVLink_heartbeat_message(
                MAV_TYPE_DODECAROTOR, MAV_AUTOPILOT_PX4, base, self.custom_mode, 4, 3
            )
        )

    def _stream(self) -> None:
        t = self.boot_ms()
        self.send(mavlink.MAVLink_local_position_ned_message(t, *self.pos_ned, *self.vel_ned))
        self.send(mavlink.MAVLink_attitude_quaternion_message(t, *self.q_ned_frd, 0.01, 0.02, 0.03))
        self.send(
            mavlink.MAVLink_position_target_local_ned_message(
                t, 1, 3072, *self.sp_pos_ned, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        self.send(mavlink.MAVLink_attitude_target_message(t, 64, list(self.q_ned_frd), 0, 0, 0, 0))
        self.send(mavlink.MAVLink_extended_sys_state_message(0, 2))  # in air
        volt = [24000, 65535, 65535, 65535, 65535, 65535, 65535, 65535, 65535, 65535]
        self.send(mavlink.MAVLink_battery_status_message(0, 0, 0, 2500, volt, 2000, 5000, 123, 87))
        if self.pwm_outputs:
            servo_us = [1500.0 + 500.0 * a / math.pi for a in self.tilt_cmd]  # MINA/MAXA -/+180
            servo_us[1] = 3000.0 - servo_us[1]
            outputs = servo_us + [1500.0] * 10 + [0.0] * 16
            self.send(mavlink.MAVLink_actuator_output_status_message(t * 1000, 16, outputs))
        else:
            outputs = [0.3] * 12 + [a / math.pi for a in self.tilt_cmd] + [0.0] * 14
            self.send(mavlink.MAVLink_actuator_output_status_message(t * 1000, 18, outputs))
        if self.with_esc:
            for base in (0, 4, 8):
                self.send(
                    mavlink.MAVLink_esc_status_message(
                        base,
                        t * 1000,
                        self.rpm[base : base + 4],
                        [self.esc_voltage] * 4,
                        [self.esc_current] * 4,
                    )
                )
        if self.with_debug_arrays:
            tilt = self.tilt_meas + self.tilt_cmd + [0.0] * 46
            self.send(mavlink.MAVLink_debug_float_array_message(t * 1000, b"TILT", 1, tilt))
            wrench = self.wrench_des_frd + self.wrench_ach_frd + [0.0] * 46
            self.send(mavlink.MAVLink_debug_float_array_message(t * 1000, b"WRENCH", 2, wrench))

    # ------------------------------------------------------------------ protocol answers
    def _statustext(self, text: str, severity: int = 4) -> None:
        self.send(mavlink.MAVLink_statustext_message(severity, text.encode()))

    def send_statustext_chunks(
        self, text: str, severity: int, text_id: int, skip: frozenset[int] = frozenset()
    ) -> None:
        """``text`` (UTF-8) as STATUSTEXT chunks of 50 bytes sharing ``text_id`` (MAVLink 2),
        leaving out the chunk numbers in ``skip``."""
        data = text.encode("utf-8")
        for seq, k in enumerate(range(0, len(data), 50)):
            if seq not in skip:
                chunk = data[k : k + 50]
                self.send(mavlink.MAVLink_statustext_message(severity, chunk, text_id, seq))

    def _ack(self, command: int, result: int) -> None:
        self.send(mavlink.MAVLink_command_ack_message(command, result, 0, 0, 255, 190))

    def _answer(self, m: Any) -> None:
        kind = m.get_type()
        if kind == "COMMAND_LONG":
            if not self.ack_commands:
                return
            if m.command == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
                if m.param1 == 1.0 and self.refuse_arm_reason:
                    self._statustext(self.refuse_arm_reason)
                    self._ack(m.command, mavlink.MAV_RESULT_DENIED)
                    return
                self.armed = m.param1 == 1.0
            elif m.command == mavlink.MAV_CMD_DO_SET_MODE:
                self.custom_mode = (int(m.param2) << 16) | (int(m.param3) << 24)
            self._ack(m.command, mavlink.MAV_RESULT_ACCEPTED)
        elif kind == "PARAM_REQUEST_LIST":
            for i, name in enumerate(sorted(self.params.values)):
                self._param_value(name, i)
        elif kind == "PARAM_REQUEST_READ":
            names = sorted(self.params.values)
            name = (
                m.param_id
                if m.param_index < 0
                else (names[m.param_index] if m.param_index < len(names) else "")
            )
            if name in self.params.values:
                self._param_value(name, names.index(name))
        elif kind == "PARAM_SET":
            names = sorted(self.params.values)
            if m.param_id in self.params.values:
                if m.param_id in self.refuse_params:
                    self.send_statustext_chunks(self.refuse_params[m.param_id], 3, text_id=7)
                elif m.param_id == "MPC_XY_VEL_MAX" and m.param_value > 20.0:
                    self._statustext("MPC_XY_VEL_MAX: value out of range [0, 20]")
                else:
                    self.params.values[m.param_id] = (m.param_value, m.param_type)
                self._param_value(m.param_id, names.index(m.param_id))
        elif kind == "LOG_REQUEST_LIST":
            n = len(self.log_data)
            if n == 0:
                self.send(mavlink.MAVLink_log_entry_message(0, 0, 0, 0, 0))
            for i, data in self.log_data.items():
                self.send(
                    mavlink.MAVLink_log_entry_message(i, n, n - 1, 1_700_000_000 + i, len(data))
                )
        elif kind == "LOG_REQUEST_DATA":
            data = self.log_data.get(m.id, b"")
            end = min(len(data), m.ofs + m.count)
            for ofs in range(m.ofs, end, 90):
                chunk = ofs // 90
                if chunk in self.drop_log_chunks:
                    self.drop_log_chunks.discard(chunk)
                    continue
                part = data[ofs : min(ofs + 90, end)]
                self.send(
                    mavlink.MAVLink_log_data_message(
                        m.id, ofs, len(part), part + bytes(90 - len(part))
                    )
                )
                if self.log_chunk_period_s > 0.0:
                    time.sleep(self.log_chunk_period_s)

    def _param_value(self, name: str, index: int) -> None:
        value, ptype = self.params.values[name]
        self.send(
            mavlink.MAVLink_param_value_message(
                name.encode(), value, ptype, len(self.params.values), index
            )
        )


class PacedPoseVehicle:
    """Streams LOCAL_POSITION_NED + ATTITUDE_QUATERNION at ``rate_hz`` to ``gcs_port`` on
    127.0.0.1 (and a HOLD heartbeat at 1 Hz), time_boot_ms = ms of monotonic time since t0.

    Unlike ``FakeVehicle`` (a protocol peer, its sends late by up to its 5 ms receive timeout),
    each tick sleeps to just before its time and spins onto the millisecond boundary, so a
    message leaves at the instant its stamp names; x moves 1 mm per tick so every pose differs.
    """

    def __init__(self, gcs_port: int, rate_hz: float = 50.0) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.dest = ("127.0.0.1", gcs_port)
        self.mav = make_mav(self, 1, 1)
        self.rate_hz = rate_hz
        self.t0_ns = time.monotonic_ns() // 1_000_000 * 1_000_000
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    @property
    def address(self) -> tuple[str, int]:
        """The peer's source address, as the ground station sees it."""
        host, port = self.sock.getsockname()[:2]
        return str(host), int(port)

    # the pymavlink encoder writes through this
    def write(self, buf: bytes) -> None:
        self.sock.sendto(buf, self.dest)

    def vehicle_time_to_monotonic_s(self, boot_ms: float) -> float:
        return (self.t0_ns + boot_ms * 1_000_000) / 1e9

    def start(self) -> PacedPoseVehicle:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.sock.close()

    def _run(self) -> None:
        period_ns = int(1e9 / self.rate_hz)
        next_ns = time.monotonic_ns() + period_ns
        next_hb_ns = 0
        k = 0
        while not self._stop.is_set():
            now = time.monotonic_ns()
            if now >= next_hb_ns:
                self.mav.send(
                    mavlink.MAVLink_heartbeat_message(
                        MAV_TYPE_DODECAROTOR, MAV_AUTOPILOT_PX4, CUSTOM_MODE_FLAG,
                        HOLD_CUSTOM_MODE, 4, 3,
                    )
                )  # fmt: skip
                next_hb_ns = now + 1_000_000_000
            time.sleep(max(0.0, (next_ns - time.monotonic_ns()) / 1e9 - 0.001))
            while time.monotonic_ns() < next_ns:
                pass
            boot_ms = (next_ns - self.t0_ns) // 1_000_000
            k += 1
            x = 0.001 * (k % 1000)
            self.mav.send(
                mavlink.MAVLink_local_position_ned_message(boot_ms, x, 0.0, -1.5, 0, 0, 0)
            )
            self.mav.send(
                mavlink.MAVLink_attitude_quaternion_message(boot_ms, 1, 0, 0, 0, 0, 0, 0, [0] * 4)
            )
            next_ns += period_ns


class SyntheticFeed:
    """Feeds real MAVLink messages (packed, then parsed, so raw bytes exist) through a state
    tracker and a recorder in the order the link uses, with a controlled clock.

    A test/benchmark driver of the recording path without sockets; the link test above covers
    the sockets.
    """

    def __init__(self, tracker: Any, recorder: Any, t0_ns: int = 1_000_000_000_000) -> None:
        self.tracker = tracker
        self.recorder = recorder
        self.enc = make_mav(None, 1, 1)
        self.dec = make_mav(None, 255, 190)
        self.t_ns = t0_ns
        self.boot_ms = 0
        self.count = 0

    def send(self, msg: Any) -> None:
        for parsed in self.dec.parse_buffer(msg.pack(self.enc)) or []:
            self.tracker.apply(parsed)
            self.recorder.on_message(parsed, self.t_ns)
            self.count += 1

    def step(
        self,
        dt_s: float,
        *,
        pos_enu: tuple[float, float, float],
        q_enu: tuple[float, float, float, float],
        sp_pos_enu: tuple[float, float, float],
        sp_q_enu: tuple[float, float, float, float],
        armed: bool = True,
        landed: bool = False,
        rpm: float = 5000.0,
        esc_v: float = 24.0,
        esc_i: float = 1.5,
        tilt: float = 0.0,
        wrench_frd: tuple[float, ...] = (0.0, 0.0, -39.24, 0.0, 0.0, 0.0),
        bat_v: float = 24.0,
        bat_i: float = 18.0,
        heartbeat: bool = False,
        vel_enu: tuple[float, float, float] = (0.0, 0.0, 0.0),
    ) -> None:
        self.t_ns += int(dt_s * 1e9)
        self.boot_ms += round(dt_s * 1000)
        t = self.boot_ms
        if heartbeat:
            base = CUSTOM_MODE_FLAG | (ARMED_FLAG if armed else 0)
            self.send(
                mavlink.MAVLink_heartbeat_message(
                    MAV_TYPE_DODECAROTOR, MAV_AUTOPILOT_PX4, base, HOLD_CUSTOM_MODE, 4, 3
                )
            )
            self.send(mavlink.MAVLink_extended_sys_state_message(0, 1 if landed else 2))
            volt = [int(bat_v * 1000)] + [65535] * 9
            self.send(
                mavlink.MAVLink_battery_status_message(
                    0, 0, 0, 2500, volt, int(bat_i * 100), -1, -1, 80
                )
            )
        q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
        self.send(mavlink.MAVLink_attitude_quaternion_message(t, *q_ned, 0.0, 0.0, 0.0))
        self.send(
            mavlink.MAVLink_local_position_ned_message(
                t, *frames.enu_to_ned(pos_enu), *frames.enu_to_ned(vel_enu)
            )
        )
        sp = frames.enu_to_ned(sp_pos_enu)
        self.send(
            mavlink.MAVLink_position_target_local_ned_message(
                t, 1, 3072, *sp, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )
        self.send(
            mavlink.MAVLink_attitude_target_message(
                t, 64, list(frames.quat_enu_flu_to_ned_frd(sp_q_enu)), 0, 0, 0, 0
            )
        )
        tilt_arr = [tilt] * 12 + [0.0] * 46
        self.send(mavlink.MAVLink_debug_float_array_message(t * 1000, b"TILT", 1, tilt_arr))
        self.send(
            mavlink.MAVLink_debug_float_array_message(
                t * 1000, b"WRENCH", 2, list(wrench_frd) * 2 + [0.0] * 46
            )
        )
        for base in (0, 4, 8):
            self.send(
                mavlink.MAVLink_esc_status_message(
                    base, t * 1000, [int(rpm)] * 4, [esc_v] * 4, [esc_i] * 4
                )
            )
