"""The onboard log's samples: PX4's uORB topics (formats in ``uorb_msgs``) and our own, filled
from a ``SimSnapshot``.

Frames as PX4's: local NED, body FRD (conversions from ``voliro_core.mavlink.frames``, the
global position by its ``local_ned_to_global`` around the simulator's home). Where PX4 fills a
field from hardware the simulator does not have, it is filled as PX4 fills an absent or
unknown value (0, or NaN where PX4 says "NaN if unknown"); docs/simulator.md lists them. The
normalised setpoints of PX4 (thrust, torque, motors, servos in [-1, 1]) are scaled by the
vehicle's own limits from its config: full thrust = 12 rotors at full thrust, full torque =
full thrust x arm length; motors and servos as ACTUATOR_OUTPUT_STATUS
(``telemetry.normalized_outputs``).
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from voliro_core.mavlink import frames
from voliro_core.mavlink.px4 import MAV_TYPE_DODECAROTOR, nav_state_of
from voliro_core.model import VehicleModel
from voliro_core.model.vehicle import N_ROTORS
from voliro_core.so3 import quat_to_euler_zyx, quat_to_rot

from voliro_sim.flight import FlightMode
from voliro_sim.mavlink import modes
from voliro_sim.mavlink.link import COMPONENT_ID, SYSTEM_ID
from voliro_sim.mavlink.telemetry import Home, normalized_outputs
from voliro_sim.mavlink.uorb_msgs import PX4_TOPICS, px4_topic_fields

Sample = tuple[str, Mapping[str, Any]]

# Our own topics (no PX4 counterpart): (ULog type, name) without the timestamp.
OWN_TOPICS: dict[str, list[tuple[str, str]]] = {
    "tilt_angles": [("float[6]", "measured_rad"), ("float[6]", "commanded_rad")],
    "rotor_outputs": [
        ("float[12]", "omega_rad_s"),
        ("float[12]", "thrust_n"),
        ("float[12]", "current_a"),
        ("float[12]", "power_w"),
    ],
    "vehicle_wrench": [("float[6]", "desired_frd"), ("float[6]", "achieved_frd")],
    "battery_energy": [("float", "energy_used_j")],
}

CPULOAD_PERIOD_S = 0.5  # PX4's load_mon publishes cpuload twice a second
SERVO_SLOTS = 8  # actuator_servos.control is float32[8]; the unused ones are NaN (disarmed)
CELL_SLOTS = 14  # battery_status.voltage_cell_v is float32[14]

# vehicle_status constants (msg/versioned/VehicleStatus.msg) and estimator_status bits
# (msg/EstimatorStatus.msg CS_*): the estimate is motion capture, i.e. external vision.
ARMING_STATE_DISARMED, ARMING_STATE_ARMED = 1, 2
VEHICLE_TYPE_ROTARY_WING = 1
_CS_BITS = (0, 1, 12, 13, 14, 24)  # tilt align, yaw align, EV pos, EV yaw, EV height, EV vel
_CS_IN_AIR = 7
_SOLUTION_OK = 0b1111  # attitude, horizontal and vertical velocity, relative position good


def px4_formats() -> dict[str, list[tuple[str, str]]]:
    """Every PX4 topic the log writes -> its ULog format."""
    return {name: px4_topic_fields(name) for name in PX4_TOPICS}


def _f32(v: Any) -> list[float]:
    """An array as the floats of a sample (NaN stays NaN: PX4 logs unknown values so)."""
    out: list[float] = np.asarray(v, dtype=np.float64).ravel().tolist()
    return out


_ZERO3 = np.zeros(3)


def _mask(nav_states: set[int]) -> int:
    return sum(1 << s for s in nav_states)


class LogTopics:
    """Turns snapshots into samples; keeps what needs the previous sample (the IMU's and the
    estimate's velocity differences, the nav-state change time, the CPU time)."""

    def __init__(self, model: VehicleModel, home: Home) -> None:
        p = model.params
        self._model = model
        self._home = home
        self._thrust_full_n = N_ROTORS * model.rotor_full_thrust_n
        self._torque_full_nm = self._thrust_full_n * p.geometry.arm_length_m
        self._g = model.gravity_m_s2
        self._cells = int(p.battery.cells_series)
        self._capacity_mah = p.battery.capacity_mah_per_pack * p.battery.packs_parallel
        self._low, self._critical = p.battery.low_fraction, p.battery.critical_fraction
        self._n_cpus = os.cpu_count() or 1
        self._platform = platform.system().upper().encode()[:10]  # as PX4's "LINUX", "NUTTX"
        # By PX4 main/sub mode, so a mode added to ``modes`` needs nothing here.
        self._nav_of = {m: int(nav_state_of(*modes.px4_mode_of(m))) for m in FlightMode}
        self._nav_mask = _mask(set(self._nav_of.values()))
        self.reset(0)

    def reset(self, boot_time_us: int) -> None:
        """A new log starts (armed at ``boot_time_us``)."""
        self._armed_us = boot_time_us
        # The receiver's UTC: the wall clock at arming, advancing with the simulated time.
        self._utc_at_arm_us = time.time_ns() // 1000
        self._takeoff_us = 0
        self._nav_state = -1
        self._nav_since_us = boot_time_us
        self._prev_fast: tuple[float, list[float], list[float]] | None = None  # t, v, omega
        self._prev_slow: tuple[float, Any] | None = None  # t, estimated velocity
        self._next_cpuload_s = -math.inf
        self._cpu = (time.process_time(), time.perf_counter())

    def fast_samples(self, snap: Any) -> Iterator[Sample]:
        """The topics PX4 logs at its control rate whose spectra Flight Review draws (only
        from 100 Hz on): IMU, angular velocity, torque setpoint. Plain-Python 3-vectors
        (``frames``' scalar forms): at this rate numpy's per-call cost dominates."""
        t_s = float(snap.time_s)
        t = int(snap.boot_time_us)
        true = snap.true_state
        v_true = true.velocity_m_s.tolist()
        w_est = snap.estimate.angular_velocity_rad_s.tolist()
        prev = self._prev_fast
        self._prev_fast = (t_s, v_true, w_est)
        dt = t_s - prev[0] if prev is not None else 0.0
        if prev is not None and dt > 0.0:
            accel = [(a - b) / dt for a, b in zip(v_true, prev[1], strict=True)]
            w_dot = [(a - b) / dt for a, b in zip(w_est, prev[2], strict=True)]
        else:
            accel, w_dot = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
        yield self._imu(true, accel, dt)
        yield "vehicle_angular_velocity", {
            "timestamp_sample": t,
            "xyz": frames.flu_to_frd(w_est),
            "xyz_derivative": frames.flu_to_frd(w_dot),
        }
        torque = frames.flu_to_frd(snap.desired_wrench_b[3:].tolist())
        k = 1.0 / self._torque_full_nm
        yield "vehicle_torque_setpoint", {
            "timestamp_sample": t,
            "xyz": (torque[0] * k, torque[1] * k, torque[2] * k),
        }

    def slow_samples(self, snap: Any) -> Iterator[Sample]:
        """The other topics, at the log's period."""
        t_s = float(snap.time_s)
        prev = self._prev_slow
        v = snap.estimate.velocity_m_s
        dt = t_s - prev[0] if prev is not None else 0.0
        accel = (v - prev[1]) / dt if prev and dt > 0 else _ZERO3
        self._prev_slow = (t_s, v)
        yield from self._status(snap)
        yield from self._estimate(snap, accel)
        yield from self._setpoints(snap)
        yield from self._actuators(snap)
        yield self._battery(snap)
        yield self._gps(snap)
        if t_s >= self._next_cpuload_s:
            self._next_cpuload_s = t_s + CPULOAD_PERIOD_S
            yield self._cpuload()
        yield from self._own(snap)

    # ------------------------------------------------------------------ topics
    def _status(self, snap: Any) -> Iterator[Sample]:
        t = int(snap.boot_time_us)
        nav = self._nav_of[snap.mode]
        if nav != self._nav_state:
            self._nav_state, self._nav_since_us = nav, t
        if self._takeoff_us == 0 and not snap.landed:
            self._takeoff_us = t
        armed = bool(snap.armed)
        yield "vehicle_status", {
            "armed_time": self._armed_us if armed else 0,
            "takeoff_time": self._takeoff_us,
            "arming_state": ARMING_STATE_ARMED if armed else ARMING_STATE_DISARMED,
            "nav_state_timestamp": self._nav_since_us,
            "nav_state_user_intention": nav,
            "nav_state": nav,
            "valid_nav_states_mask": self._nav_mask,
            "can_set_nav_states_mask": self._nav_mask,
            "vehicle_type": VEHICLE_TYPE_ROTARY_WING,
            "system_type": MAV_TYPE_DODECAROTOR,
            "system_id": SYSTEM_ID,
            "component_id": COMPONENT_ID,
            "safety_off": True,
            "power_input_valid": True,
            "pre_flight_checks_pass": True,
        }
        flags = sum(1 << b for b in _CS_BITS) | (0 if snap.landed else 1 << _CS_IN_AIR)
        yield "estimator_status", {
            "timestamp_sample": t,
            "control_mode_flags": flags,
            "solution_status_flags": _SOLUTION_OK,
        }

    def _estimate(self, snap: Any, accel_enu: Any) -> Iterator[Sample]:
        t = int(snap.boot_time_us)
        est, h = snap.estimate, self._home
        p = frames.enu_to_ned(est.position_m)
        v = frames.enu_to_ned(est.velocity_m_s)
        a = frames.enu_to_ned(accel_enu)
        q = frames.quat_enu_flu_to_ned_frd(est.quat_wxyz.tolist())
        heading = quat_to_euler_zyx(q)[2]
        yield "vehicle_local_position", {
            "timestamp_sample": t,
            "xy_valid": True, "z_valid": True, "v_xy_valid": True, "v_z_valid": True,
            "x": p[0], "y": p[1], "z": p[2],
            "vx": v[0], "vy": v[1], "vz": v[2], "z_deriv": v[2],
            "ax": a[0], "ay": a[1], "az": a[2],
            "heading": heading, "unaided_heading": heading, "heading_good_for_control": True,
            "xy_global": True, "z_global": True, "ref_timestamp": self._armed_us,
            "ref_lat": h.lat_deg, "ref_lon": h.lon_deg, "ref_alt": h.alt_amsl_m,
            # No speed or height limits from the estimator (PX4: INFINITY when not limiting).
            "vxy_max": math.inf, "vz_max": math.inf,
            "hagl_min": math.inf, "hagl_max_z": math.inf, "hagl_max_xy": math.inf,
        }  # fmt: skip
        lat, lon, alt = frames.local_ned_to_global(p, h.lat_deg, h.lon_deg, h.alt_amsl_m)
        yield "vehicle_global_position", {
            "timestamp_sample": t,
            "lat": lat, "lon": lon, "alt": alt, "alt_ellipsoid": alt,
            "lat_lon_valid": True, "alt_valid": True,
            "terrain_alt": h.alt_amsl_m, "terrain_alt_valid": True,  # flat ground at home
        }  # fmt: skip
        yield "vehicle_attitude", {"timestamp_sample": t, "q": q}

    def _setpoints(self, snap: Any) -> Iterator[Sample]:
        force = frames.flu_to_frd(snap.desired_wrench_b[:3].tolist())
        thrust_body = [c / self._thrust_full_n for c in force]
        yield "vehicle_thrust_setpoint", {
            "timestamp_sample": int(snap.boot_time_us),
            "xyz": thrust_body,
        }
        sp = snap.setpoint
        if sp is None:
            return
        q_d = frames.quat_enu_flu_to_ned_frd(sp.quat_wxyz.tolist())
        rates_frd = frames.flu_to_frd(sp.angular_velocity_rad_s.tolist())
        R_sp = quat_to_rot(sp.quat_wxyz)
        # World-frame yaw rate of the setpoint (its body rates are in its own frame); NED yaw
        # turns the other way round the vertical.
        yawspeed = -float((R_sp @ np.asarray(sp.angular_velocity_rad_s))[2])
        force_world = R_sp @ np.asarray(snap.desired_wrench_b[:3])
        pos = frames.enu_to_ned(sp.position_m)
        vel = frames.enu_to_ned(sp.velocity_m_s)
        yield "vehicle_local_position_setpoint", {
            "x": pos[0], "y": pos[1], "z": pos[2],
            "yaw": quat_to_euler_zyx(q_d)[2], "yawspeed": yawspeed,
            "vx": vel[0], "vy": vel[1], "vz": vel[2],
            "acceleration": frames.enu_to_ned(sp.acceleration_m_s2),
            "jerk": [math.nan] * 3,  # not part of the 6-DOF setpoint (PX4: NaN, uncontrolled)
            "thrust": [c / self._thrust_full_n for c in frames.enu_to_ned(force_world.tolist())],
        }  # fmt: skip
        yield "vehicle_attitude_setpoint", {"q_d": q_d, "thrust_body": thrust_body}
        yield "vehicle_rates_setpoint", {
            "roll": rates_frd[0], "pitch": rates_frd[1], "yaw": rates_frd[2],
            "thrust_body": thrust_body,
        }  # fmt: skip

    def _actuators(self, snap: Any) -> Iterator[Sample]:
        t = int(snap.boot_time_us)
        motors, tilt = normalized_outputs(snap, self._model)
        yield "actuator_motors", {"timestamp_sample": t, "control": motors}
        servos = tilt + [math.nan] * (SERVO_SLOTS - len(tilt))
        yield "actuator_servos", {"timestamp_sample": t, "control": servos}

    def _battery(self, snap: Any) -> Sample:
        v = float(snap.battery_voltage_v)
        remaining = float(snap.battery_remaining)
        cells = [v / self._cells] * min(self._cells, CELL_SLOTS)
        cells += [0.0] * (CELL_SLOTS - len(cells))
        warning = 2 if remaining <= self._critical else 1 if remaining <= self._low else 0
        return "battery_status", {
            "id": 1, "connected": True,
            "voltage_v": v, "current_a": float(snap.battery_current_a),
            "current_average_a": float(snap.battery_current_a),
            # remaining is 1 - charge drawn / capacity (coulomb counting), so this is exact.
            "discharged_mah": (1.0 - remaining) * self._capacity_mah,
            "remaining": remaining, "scale": 1.0,
            "time_remaining_s": math.nan, "temperature": math.nan,
            "voltage_cell_v": cells, "warning": warning,
            "ocv_estimate": math.nan, "ocv_estimate_filtered": math.nan,
            "internal_resistance_estimate": math.nan,
            "cell_count": self._cells, "capacity": min(65535, round(self._capacity_mah)),
        }  # fmt: skip

    def _imu(self, true: Any, accel_enu: list[float], dt_s: float) -> Sample:
        """An ideal IMU on the true state: the accelerometer is the specific force averaged
        over the sample period (delta-v / dt minus gravity), as PX4's integrated IMU data."""
        R = quat_to_rot(true.quat_wxyz)
        specific_world = [accel_enu[0], accel_enu[1], accel_enu[2] + self._g]
        dt_us = max(0, round(dt_s * 1e6))
        return "sensor_combined", {
            "gyro_rad": frames.flu_to_frd(true.angular_velocity_rad_s.tolist()),
            "gyro_integral_dt": dt_us,
            "accelerometer_m_s2": frames.flu_to_frd((R.T @ specific_world).tolist()),
            "accelerometer_integral_dt": dt_us,
        }

    def _gps(self, snap: Any) -> Sample:
        """An ideal receiver at the true position (no GNSS error model here)."""
        true, h = snap.true_state, self._home
        ned = frames.enu_to_ned(true.position_m.tolist())
        lat, lon, alt = frames.local_ned_to_global(ned, h.lat_deg, h.lon_deg, h.alt_amsl_m)
        vn, ve, vd = frames.enu_to_ned(true.velocity_m_s)
        return "vehicle_gps_position", {
            "timestamp_sample": int(snap.boot_time_us),
            "latitude_deg": lat, "longitude_deg": lon,
            "altitude_msl_m": alt, "altitude_ellipsoid_m": alt,
            "fix_type": 3,  # FIX_TYPE_3D
            "vel_m_s": math.hypot(vn, ve), "vel_n_m_s": vn, "vel_e_m_s": ve, "vel_d_m_s": vd,
            "cog_rad": math.atan2(ve, vn), "vel_ned_valid": True,
            "time_utc_usec": self._utc_at_arm_us + int(snap.boot_time_us) - self._armed_us,
            "heading": math.nan, "heading_offset": math.nan,
        }  # fmt: skip

    def _cpuload(self) -> Sample:
        """The simulator process's real share of this machine's CPUs and memory."""
        cpu, wall = time.process_time(), time.perf_counter()
        d_cpu, d_wall = cpu - self._cpu[0], wall - self._cpu[1]
        self._cpu = (cpu, wall)
        load = d_cpu / (d_wall * self._n_cpus) if d_wall > 0 else 0.0
        return "cpuload", {
            "platform": self._platform,
            "load": min(1.0, max(0.0, load)),
            "ram_usage": _ram_usage(),
        }

    def _own(self, snap: Any) -> Iterator[Sample]:
        yield "tilt_angles", {
            "measured_rad": _f32(snap.alpha_meas_rad),
            "commanded_rad": _f32(snap.alpha_cmd_rad),
        }
        yield "rotor_outputs", {
            "omega_rad_s": _f32(snap.rotor_omega_rad_s),
            "thrust_n": _f32(snap.rotor_thrust_n),
            "current_a": _f32(snap.rotor_current_a),
            "power_w": _f32(snap.rotor_power_w),
        }
        yield "vehicle_wrench", {
            "desired_frd": frames.wrench_flu_to_frd(snap.desired_wrench_b.tolist()),
            "achieved_frd": frames.wrench_flu_to_frd(snap.achieved_wrench_b.tolist()),
        }
        yield "battery_energy", {"energy_used_j": float(snap.energy_used_j)}


def _ram_usage() -> float:
    """Resident memory / physical memory (Linux /proc; 0 where that is not available)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            resident_pages = int(f.read().split()[1])
        return resident_pages / os.sysconf("SC_PHYS_PAGES")
    except (OSError, ValueError, IndexError):
        return 0.0
