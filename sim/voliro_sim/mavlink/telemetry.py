"""Telemetry messages built from a ``SimSnapshot``: the PX4-like streams (docs/mavlink.md).

Each builder takes the link's pymavlink object and a snapshot and returns the messages of one
stream (ESC_STATUS and ESC_INFO are 3 batches of 4 ESCs, DEBUG_FLOAT_ARRAY is TILT + WRENCH).
Frames go through ``frames.py``; values are only rescaled to MAVLink's units, never computed.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_euler_zyx

from voliro_sim.flight.params import ParameterStore
from voliro_sim.mavlink import health, modes, sensors
from voliro_sim.physics import SimConfig

INT16_MAX = 32767
UINT16_MAX = 65535
N_ESC_PER_MESSAGE = 4
DEBUG_ARRAY_LEN = 58
TILT_ARRAY_ID = 1
WRENCH_ARRAY_ID = 2

# PX4 SITL's default home (Zurich, Irchel park), documented in docs/mavlink.md.
DEFAULT_HOME_LAT_DEG = 47.397742
DEFAULT_HOME_LON_DEG = 8.545594
DEFAULT_HOME_ALT_M = 488.0


@dataclass(frozen=True)
class Home:
    lat_deg: float = DEFAULT_HOME_LAT_DEG
    lon_deg: float = DEFAULT_HOME_LON_DEG
    alt_amsl_m: float = DEFAULT_HOME_ALT_M


@dataclass(frozen=True)
class NedView:
    """A state (estimate, true state or setpoint) in MAVLink's frames, world NED and body FRD,
    as plain floats (``frames``' scalar path), values as they are: each builder decides what a
    non-finite one becomes."""

    position_m: frames.Vec3
    velocity_m_s: frames.Vec3
    quat_wxyz: frames.Quat  # body FRD -> world NED, w >= 0
    rates_rad_s: frames.Vec3  # body FRD
    euler_rad: frames.Vec3  # roll, pitch, yaw of quat_wxyz


def ned_view(state: Any) -> NedView:
    q_ned = frames.quat_enu_flu_to_ned_frd(_seq(state.quat_wxyz))
    return NedView(
        position_m=frames.enu_to_ned(_seq(state.position_m)),
        velocity_m_s=frames.enu_to_ned(_seq(state.velocity_m_s)),
        quat_wxyz=q_ned,
        rates_rad_s=frames.flu_to_frd(_seq(state.angular_velocity_rad_s)),
        euler_rad=quat_to_euler_zyx(q_ned),
    )


def _seq(v: Any) -> Any:
    """A numpy vector as a list of floats (indexing floats beats indexing an array)."""
    return v.tolist() if isinstance(v, np.ndarray) else v


@dataclass
class TelemetryContext:
    model: VehicleModel
    home: Home
    params: ParameterStore
    sim_config: SimConfig  # the simulated sensors' noise and latency (ESTIMATOR_STATUS)
    failures: health.SensorFailures = field(default_factory=health.SensorFailures)
    # The NED views of the current sample's states, by identity (``ned``); emptied by
    # ``new_sample`` before each round of streams, as the states change with every period.
    _views: dict[int, tuple[Any, NedView]] = field(default_factory=dict, repr=False)

    def ned(self, state: Any) -> NedView:
        """``ned_view(state)``, converted once per sample for every stream that sends it."""
        hit = self._views.get(id(state))
        if hit is not None and hit[0] is state:
            return hit[1]
        view = ned_view(state)
        self._views[id(state)] = (state, view)  # the state is kept: its id stays unique
        return view

    def new_sample(self) -> None:
        self._views.clear()


Builder = Callable[[Any, Any, TelemetryContext], list[Any]]


def _f(x: Any) -> float:
    v = float(x)
    return v if math.isfinite(v) else 0.0


def _fl(v: Any) -> list[float]:
    out: list[float] = np.asarray(v, dtype=np.float64).ravel().tolist()
    return _finite(out)


def _finite(values: Any) -> list[float]:
    """Floats as MAVLink carries them here: a non-finite one becomes 0.0."""
    out = list(values)
    if all(math.isfinite(x) for x in out):
        return out
    return [x if math.isfinite(x) else 0.0 for x in out]


def time_boot_ms(snap: Any) -> int:
    return int(snap.boot_time_us // 1000) & 0xFFFFFFFF


def heartbeat(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    if snap.crashed:
        status = mavlink.MAV_STATE_EMERGENCY
    elif snap.armed:
        status = mavlink.MAV_STATE_ACTIVE
    else:
        status = mavlink.MAV_STATE_STANDBY
    return [
        mav.heartbeat_encode(
            mavlink.MAV_TYPE_DODECAROTOR,
            mavlink.MAV_AUTOPILOT_PX4,
            modes.base_mode_of(snap.mode, bool(snap.armed)),
            modes.custom_mode_of(snap.mode),
            status,
        )
    ]


def attitude(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    est = ctx.ned(snap.estimate)
    roll, pitch, yaw = est.euler_rad
    p, q, r = _finite(est.rates_rad_s)
    return [mav.attitude_encode(time_boot_ms(snap), roll, pitch, yaw, p, q, r)]


def attitude_quaternion(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    est = ctx.ned(snap.estimate)
    qw, qx, qy, qz = _finite(est.quat_wxyz)
    p, q, r = _finite(est.rates_rad_s)
    return [mav.attitude_quaternion_encode(time_boot_ms(snap), qw, qx, qy, qz, p, q, r, [0.0] * 4)]


def local_position_ned(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    est = ctx.ned(snap.estimate)
    x, y, z = _finite(est.position_m)
    vx, vy, vz = _finite(est.velocity_m_s)
    return [mav.local_position_ned_encode(time_boot_ms(snap), x, y, z, vx, vy, vz)]


def odometry(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    est = snap.estimate
    ned = ctx.ned(est)
    x, y, z = _finite(ned.position_m)
    # Velocity in the child frame (body FRD), as PX4 sends it.
    v_flu = est.R.T @ np.asarray(est.velocity_m_s, dtype=np.float64)
    vx, vy, vz = _finite(frames.flu_to_frd(_seq(v_flu)))
    p, q, r = _finite(ned.rates_rad_s)
    nan21 = [math.nan] + [0.0] * 20  # first element NaN: covariance unknown
    return [
        mav.odometry_encode(
            int(snap.boot_time_us),
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_BODY_FRD,
            x,
            y,
            z,
            _finite(ned.quat_wxyz),
            vx,
            vy,
            vz,
            p,
            q,
            r,
            nan21,
            nan21,
            0,
            mavlink.MAV_ESTIMATOR_TYPE_MOCAP,
            100,
        )
    ]


def global_position_int(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    est = ctx.ned(snap.estimate)
    ned = est.position_m
    h = ctx.home
    lat, lon, alt = frames.local_ned_to_global(ned, h.lat_deg, h.lon_deg, h.alt_amsl_m)
    vx, vy, vz = _finite(est.velocity_m_s)
    _, _, yaw = est.euler_rad
    hdg = round(math.degrees(yaw) * 100.0) % 36000
    return [
        mav.global_position_int_encode(
            time_boot_ms(snap),
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            round(-_f(ned[2]) * 1000.0),
            round(vx * 100),
            round(vy * 100),
            round(vz * 100),
            hdg,
        )
    ]


def hil_state_quaternion(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    """Simulation-only ground truth (PX4 SITL streams it from the *_groundtruth topics): the
    TRUE attitude, body rates, position and velocity, not the estimate. Airspeeds and
    accelerations are 0 (not provided: no airspeed sensor, no accelerometer model)."""
    true = ctx.ned(snap.true_state)
    q_ned = _finite(true.quat_wxyz)
    p, q, r = _finite(true.rates_rad_s)
    h = ctx.home
    lat, lon, alt = frames.local_ned_to_global(
        true.position_m, h.lat_deg, h.lon_deg, h.alt_amsl_m
    )
    vx, vy, vz = _finite(true.velocity_m_s)
    return [
        mav.hil_state_quaternion_encode(
            int(snap.boot_time_us),
            q_ned,
            p,
            q,
            r,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            round(vx * 100),
            round(vy * 100),
            round(vz * 100),
            0,
            0,
            0,
            0,
            0,
        )
    ]


def home_position(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    h = ctx.home
    return [
        mav.home_position_encode(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_amsl_m * 1000.0),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            int(snap.boot_time_us),
        )
    ]


def attitude_target(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    sp = snap.setpoint
    if sp is None:
        return []
    ned = ctx.ned(sp)
    qw, qx, qy, qz = _finite(ned.quat_wxyz)
    p, q, r = _finite(ned.rates_rad_s)
    # Collective thrust: the desired body force over the 12 rotors' full thrust (0..1).
    full_n = len(snap.rotor_thrust_n) * ctx.model.rotor_full_thrust_n
    thrust = _f(np.linalg.norm(np.asarray(snap.desired_wrench_b[0:3])) / full_n)
    return [mav.attitude_target_encode(time_boot_ms(snap), 0, [qw, qx, qy, qz], p, q, r, thrust)]


def position_target_local_ned(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    sp = snap.setpoint
    if sp is None:
        return []
    ned = ctx.ned(sp)
    x, y, z = _finite(ned.position_m)
    vx, vy, vz = _finite(ned.velocity_m_s)
    ax, ay, az = _finite(frames.enu_to_ned(_seq(sp.acceleration_m_s2)))
    _, _, yaw = ned.euler_rad
    yaw_rate = _f(ned.rates_rad_s[2])
    return [
        mav.position_target_local_ned_encode(
            time_boot_ms(snap),
            mavlink.MAV_FRAME_LOCAL_NED,
            0,
            x,
            y,
            z,
            vx,
            vy,
            vz,
            ax,
            ay,
            az,
            yaw,
            yaw_rate,
        )
    ]


def _remaining_pct(snap: Any) -> int:
    return max(0, min(100, round(_f(snap.battery_remaining) * 100.0)))


def sys_status(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    # Sensor bits as PX4's health report sets them (health.py).
    report = health.health_report(snap, ctx.failures, ctx.params)
    return [
        mav.sys_status_encode(
            report.present,
            report.enabled,
            report.health,
            0,
            round(_f(snap.battery_voltage_v) * 1000.0),
            round(_f(snap.battery_current_a) * 100.0),
            _remaining_pct(snap),
            0,
            0,
            0,
            0,
            0,
            0,
            report.present_extended,
            report.enabled_extended,
            report.health_extended,
        )
    ]


def extended_sys_state(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    from voliro_sim.flight import FlightMode

    if snap.landed:
        landed = mavlink.MAV_LANDED_STATE_ON_GROUND
    elif snap.mode == FlightMode.TAKEOFF:
        landed = mavlink.MAV_LANDED_STATE_TAKEOFF
    elif snap.mode == FlightMode.LAND:
        landed = mavlink.MAV_LANDED_STATE_LANDING
    else:
        landed = mavlink.MAV_LANDED_STATE_IN_AIR
    return [mav.extended_sys_state_encode(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)]


def battery_status(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    if ctx.failures.is_off(health.FailureUnit.SYSTEM_BATTERY):
        return []  # injected "off": the battery publishes nothing (PX4 battery_simulator)
    b = ctx.model.params.battery
    cells = b.cells_series
    cell_mv = round(_f(snap.battery_voltage_v) / cells * 1000.0)
    voltages = [min(cell_mv, UINT16_MAX - 1)] * min(cells, 10) + [UINT16_MAX] * (
        10 - min(cells, 10)
    )
    capacity_mah = b.capacity_mah_per_pack * b.packs_parallel
    consumed_mah = round((1.0 - _f(snap.battery_remaining)) * capacity_mah)
    remaining = _f(snap.battery_remaining)
    if remaining <= b.critical_fraction:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_CRITICAL
    elif remaining <= b.low_fraction:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_LOW
    else:
        charge = mavlink.MAV_BATTERY_CHARGE_STATE_OK
    return [
        mav.battery_status_encode(
            0,
            mavlink.MAV_BATTERY_FUNCTION_ALL,
            mavlink.MAV_BATTERY_TYPE_LIPO,
            INT16_MAX,
            voltages,
            round(_f(snap.battery_current_a) * 100.0),
            consumed_mah,
            round(_f(snap.energy_used_j) / 100.0),
            _remaining_pct(snap),
            0,
            charge,
            [0, 0, 0, 0],
            0,
            0,
        )
    ]


def esc_status(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    rpm = (np.asarray(snap.rotor_omega_rad_s, dtype=np.float64) * 60.0 / (2.0 * math.pi)).tolist()
    current = _fl(snap.rotor_current_a)
    volts = _f(snap.battery_voltage_v)
    out = []
    for first in range(0, len(rpm), N_ESC_PER_MESSAGE):
        sl = slice(first, first + N_ESC_PER_MESSAGE)
        out.append(
            mav.esc_status_encode(
                first,
                int(snap.boot_time_us),
                [round(_f(r)) for r in rpm[sl]],
                [volts] * N_ESC_PER_MESSAGE,
                current[sl],
            )
        )
    return out


class _Counter:
    value = 0


def esc_info(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    n = len(snap.rotor_omega_rad_s)
    _Counter.value = (_Counter.value + 1) & 0xFFFF
    online = 0 if snap.crashed else 0b1111
    return [
        mav.esc_info_encode(
            first,
            int(snap.boot_time_us),
            _Counter.value,
            n,
            0,
            online,
            [0] * 4,
            [0] * 4,
            [INT16_MAX] * 4,
        )
        for first in range(0, n, N_ESC_PER_MESSAGE)
    ]


def normalized_outputs(snap: Any, model: VehicleModel) -> tuple[list[float], list[float]]:
    """(rotors, tilt servos) as PX4's normalised actuator outputs: rotor thrust over its full
    thrust; wrap(alpha) in [-pi, pi] mapped to -1..1 (CA_SV_TL*_MINA/MAXA = -/+180). Shared by
    ACTUATOR_OUTPUT_STATUS and the onboard log's actuator_motors / actuator_servos."""
    full_n = model.rotor_full_thrust_n
    rotors = [_f(t) / full_n for t in snap.rotor_thrust_n]
    alpha = np.asarray(snap.alpha_cmd_rad, dtype=np.float64)
    wrapped = (alpha + math.pi) % (2.0 * math.pi) - math.pi
    return rotors, [_f(a) / math.pi for a in wrapped]


def actuator_output_status(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    rotors, tilts = normalized_outputs(snap, ctx.model)
    values = rotors + tilts
    return [
        mav.actuator_output_status_encode(
            int(snap.boot_time_us), len(values), values + [0.0] * (32 - len(values))
        )
    ]


def _debug_array(mav: Any, snap: Any, name: bytes, array_id: int, data: list[float]) -> Any:
    return mav.debug_float_array_encode(
        int(snap.boot_time_us), name, array_id, data + [0.0] * (DEBUG_ARRAY_LEN - len(data))
    )


def debug_float_array(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    tilt = _fl(snap.alpha_meas_rad) + _fl(snap.alpha_cmd_rad)
    wrench = _finite(frames.wrench_flu_to_frd(_seq(snap.desired_wrench_b))) + _finite(
        frames.wrench_flu_to_frd(_seq(snap.achieved_wrench_b))
    )
    return [
        _debug_array(mav, snap, b"TILT", TILT_ARRAY_ID, tilt),
        _debug_array(mav, snap, b"WRENCH", WRENCH_ARRAY_ID, wrench),
    ]


def system_time(mav: Any, snap: Any, ctx: TelemetryContext) -> list[Any]:
    return [mav.system_time_encode(int(time.time() * 1e6), time_boot_ms(snap))]


# message id -> (builder, default rate in Hz on both links; 0 = only on request). Near PX4's
# defaults for a GCS link; TILT and WRENCH at the 50 Hz of the contract (docs/architecture.md).
STREAMS: dict[int, tuple[Builder, float]] = {
    mavlink.MAVLINK_MSG_ID_HEARTBEAT: (heartbeat, 1.0),
    mavlink.MAVLINK_MSG_ID_SYS_STATUS: (sys_status, 1.0),
    mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: (extended_sys_state, 2.0),
    mavlink.MAVLINK_MSG_ID_BATTERY_STATUS: (battery_status, 1.0),
    mavlink.MAVLINK_MSG_ID_SYSTEM_TIME: (system_time, 1.0),
    mavlink.MAVLINK_MSG_ID_ATTITUDE: (attitude, 20.0),
    mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION: (attitude_quaternion, 20.0),
    mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED: (local_position_ned, 20.0),
    mavlink.MAVLINK_MSG_ID_ODOMETRY: (odometry, 10.0),
    mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: (global_position_int, 5.0),
    mavlink.MAVLINK_MSG_ID_HOME_POSITION: (home_position, 0.5),
    mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET: (attitude_target, 10.0),
    mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED: (position_target_local_ned, 10.0),
    mavlink.MAVLINK_MSG_ID_ESC_STATUS: (esc_status, 10.0),
    mavlink.MAVLINK_MSG_ID_ESC_INFO: (esc_info, 1.0),
    mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS: (actuator_output_status, 10.0),
    mavlink.MAVLINK_MSG_ID_DEBUG_FLOAT_ARRAY: (debug_float_array, 50.0),
    # PX4 SITL's rate on the simulator link (px4-rc.mavlink: HIL_STATE_QUATERNION 25 Hz).
    mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION: (hil_state_quaternion, 25.0),
    # GPS_RAW_INT, ESTIMATOR_STATUS, VFR_HUD at PX4's GCS-link rates (sensors.py).
    **sensors.STREAMS,
}
