"""Field decoding for the tracker: one MAVLink message's units and sentinels -> SI values.

Pure functions of one message (no state): the tracker decides what to keep and when. Units
as on the wire (docs/mavlink.md): battery mV, cA, %, hJ; HOME_POSITION degE7 and mm;
ACTUATOR_OUTPUT_STATUS as the simulator normalises it (rotors 0..1, tilt servos -1..1).
``implausible`` says why a message's numbers cannot be measurements (NaN, inf, out of range).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, NamedTuple

from voliro_core.mavlink.params import MAV_PARAM_TYPE_REAL32
from voliro_core.mavlink.px4 import mode_name_of_custom_mode
from voliro_core.model import N_ARMS, N_ROTORS

MAV_MODE_FLAG_SAFETY_ARMED = 128
MAV_AUTOPILOT_PX4 = 12
MAV_AUTOPILOT_NAMES = {3: "ArduPilot", MAV_AUTOPILOT_PX4: "PX4", 0: "Generic"}
UINT16_MAX = 65535
TILT_SERVO_FIRST_OUTPUT = N_ROTORS  # ACTUATOR_OUTPUT_STATUS actuator[12:18]


class Heartbeat(NamedTuple):
    autopilot: str
    armed: bool
    custom_mode: int
    mode: str  # PX4's name of the custom mode, "CUSTOM n" for other autopilots


class BatteryReading(NamedTuple):
    """None where the message says "not provided"."""

    voltage_v: float | None
    current_a: float | None
    remaining: float | None  # 0..1
    energy_used_j: float | None


class HomePosition(NamedTuple):
    """HOME_POSITION: the home's global position and its point in the local NED frame."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    x_ned_m: float
    y_ned_m: float
    z_ned_m: float


class GlobalPosition(NamedTuple):
    """GLOBAL_POSITION_INT: the vehicle's fused global position (PX4 sends it only while the
    estimator has one: GNSS outdoors)."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float


def global_position(m: Any) -> GlobalPosition:
    return GlobalPosition(m.lat * 1e-7, m.lon * 1e-7, m.alt * 1e-3)


def heartbeat(m: Any) -> Heartbeat:
    custom_mode = int(m.custom_mode)
    return Heartbeat(
        autopilot=MAV_AUTOPILOT_NAMES.get(m.autopilot, f"MAV_AUTOPILOT {m.autopilot}"),
        armed=bool(m.base_mode & MAV_MODE_FLAG_SAFETY_ARMED),
        custom_mode=custom_mode,
        mode=mode_name_of_custom_mode(custom_mode)
        if m.autopilot == MAV_AUTOPILOT_PX4
        else f"CUSTOM {custom_mode}",
    )


def _current_and_remaining(m: Any) -> tuple[float | None, float | None]:
    current = m.current_battery / 100.0 if m.current_battery >= 0 else None
    remaining = m.battery_remaining / 100.0 if m.battery_remaining >= 0 else None
    return current, remaining


def battery_of_sys_status(m: Any) -> BatteryReading:
    """SYS_STATUS (the fallback without BATTERY_STATUS): no energy figure."""
    voltage = m.voltage_battery / 1000.0 if m.voltage_battery != UINT16_MAX else None
    return BatteryReading(voltage, *_current_and_remaining(m), None)


def battery_of_battery_status(m: Any) -> BatteryReading:
    """BATTERY_STATUS: pack voltage as the sum of the reported cells (extension cells too)."""
    cells = [v for v in m.voltages if v != UINT16_MAX]
    cells += [v for v in getattr(m, "voltages_ext", ()) if v not in (0, UINT16_MAX)]
    voltage = sum(cells) / 1000.0 if cells else None
    energy = m.energy_consumed * 100.0 if m.energy_consumed >= 0 else None  # hJ, -1 = none
    return BatteryReading(voltage, *_current_and_remaining(m), energy)


def home_position(m: Any) -> HomePosition:
    return HomePosition(
        m.latitude * 1e-7, m.longitude * 1e-7, m.altitude * 1e-3, float(m.x), float(m.y), float(m.z)
    )


def normalised_outputs(out: Any, active: int) -> tuple[list[float | None], list[float | None]]:
    """Rotor outputs (0..1) and tilt servo positions (-1..1) in the simulator's layout:
    rotors on outputs 0..11, tilt servos on 12..17 (docs/architecture.md); a value out of
    its range, or past ``active``, is not interpreted."""
    rotors = [
        float(out[j]) if j < active and 0.0 <= out[j] <= 1.0 else None for j in range(N_ROTORS)
    ]
    servos = [
        float(out[k]) if k < active and -1.0 <= out[k] <= 1.0 else None
        for k in range(TILT_SERVO_FIRST_OUTPUT, TILT_SERVO_FIRST_OUTPUT + N_ARMS)
    ]
    return rotors, servos


# ---------------------------------------------------------------------- plausibility
# Bounds past which a number is not a measurement but a fault (or an attack): generous for
# any multirotor, so a real flight never reaches them. A message with a value past its
# bound, or not finite, is rejected whole by the tracker and counted (docs/api.md).
POSITION_LIMIT_M = 1.0e5  # local NED position: 100 km from the origin
VELOCITY_LIMIT_M_S = 300.0  # |v| above any multirotor's speed
ANGULAR_RATE_LIMIT_RAD_S = 100.0  # per axis, ~16 turns/s
QUAT_NORM_TOLERANCE = 0.1  # float32 unit quaternions are within 1e-6 of norm 1
EULER_LIMIT_RAD = math.pi + 0.01  # ATTITUDE roll, pitch, yaw are in [-pi, pi]
TILT_LIMIT_RAD = 2.0 * math.pi
WRENCH_LIMIT = 1.0e5  # N or N m, per component
ESC_VOLTAGE_LIMIT_V = 1000.0
ESC_CURRENT_LIMIT_A = 1000.0

# The state fields each checked stream (``stream_of``) sets: stale while its latest message
# was rejected (VehicleState.stale), the last good values kept.
STALE_FIELDS: dict[str, tuple[str, ...]] = {
    "LOCAL_POSITION_NED": ("position_m", "velocity_m_s", "tracking"),
    "ATTITUDE_QUATERNION": ("quat_wxyz", "euler_deg", "angular_velocity_rad_s", "tracking"),
    "ATTITUDE": ("quat_wxyz", "euler_deg", "angular_velocity_rad_s", "tracking"),
    "POSITION_TARGET_LOCAL_NED": ("setpoint", "tracking"),
    "ATTITUDE_TARGET": ("setpoint", "tracking"),
    "DEBUG_FLOAT_ARRAY TILT": ("arms",),
    "DEBUG_FLOAT_ARRAY WRENCH": ("wrench",),
    "ESC_STATUS": ("rotors", "total_power_w"),
    "HOME_POSITION": (),  # not in the state: kept for the report's geodetic origin
    "GLOBAL_POSITION_INT": ("global_position",),
    "PARAM_VALUE": (),  # output mapping and tilt limits (arms.tilt_cmd_rad through them)
}


def stream_of(msg_type: str, m: Any) -> str:
    """The key of ``STALE_FIELDS`` for a message: its type, with the array name for arrays."""
    return f"{msg_type} {m.name}" if msg_type == "DEBUG_FLOAT_ARRAY" else msg_type


def _bounded(name: str, values: Sequence[float], limit: float) -> str | None:
    for k, v in enumerate(values):
        if not math.isfinite(v):
            return f"{name}[{k}] is {v}"
        if abs(v) > limit:
            return f"{name}[{k}] = {v:g} is beyond {limit:g}"
    return None


def _speed(name: str, v: Sequence[float]) -> str | None:
    why = _bounded(name, v, VELOCITY_LIMIT_M_S)
    if why is None and math.hypot(*v) > VELOCITY_LIMIT_M_S:
        return f"|{name}| = {math.hypot(*v):g} m/s is beyond {VELOCITY_LIMIT_M_S:g}"
    return why


def _unit_quat(name: str, q: Sequence[float]) -> str | None:
    why = _bounded(name, q, 1.0 + QUAT_NORM_TOLERANCE)
    norm = math.sqrt(sum(x * x for x in q))
    if why is None and abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
        return f"|{name}| = {norm:g} is not 1 (tolerance {QUAT_NORM_TOLERANCE:g})"
    return why


def _first(*reasons: str | None) -> str | None:
    return next((r for r in reasons if r is not None), None)


def _rates(m: Any) -> str | None:
    return _bounded("rates", (m.rollspeed, m.pitchspeed, m.yawspeed), ANGULAR_RATE_LIMIT_RAD_S)


def _local_position(m: Any) -> str | None:
    return _first(
        _bounded("position", (m.x, m.y, m.z), POSITION_LIMIT_M),
        _speed("velocity", (m.vx, m.vy, m.vz)),
    )


def _attitude_quaternion(m: Any) -> str | None:
    return _first(_unit_quat("q", (m.q1, m.q2, m.q3, m.q4)), _rates(m))


def _attitude(m: Any) -> str | None:
    return _first(_bounded("euler", (m.roll, m.pitch, m.yaw), EULER_LIMIT_RAD), _rates(m))


def _position_target(m: Any) -> str | None:
    # only the parts the type mask says are used (the ignored ones may hold anything)
    return _first(
        None if m.type_mask & 0b111 else _bounded("position", (m.x, m.y, m.z), POSITION_LIMIT_M),
        None if m.type_mask & 0b111000 else _speed("velocity", (m.vx, m.vy, m.vz)),
    )


def _attitude_target(m: Any) -> str | None:
    return None if m.type_mask & 128 else _unit_quat("q", m.q)


def _debug_float_array(m: Any) -> str | None:
    if (m.name, m.array_id) == ("TILT", 1):
        return _bounded("tilt", m.data[0 : 2 * N_ARMS], TILT_LIMIT_RAD)
    if (m.name, m.array_id) == ("WRENCH", 2):
        return _bounded("wrench", m.data[0:12], WRENCH_LIMIT)
    return None  # other arrays are not read


def _esc_status(m: Any) -> str | None:
    return _first(
        _bounded("voltage", m.voltage, ESC_VOLTAGE_LIMIT_V),
        _bounded("current", m.current, ESC_CURRENT_LIMIT_A),
    )


def _home_position(m: Any) -> str | None:
    return _bounded("local position", (m.x, m.y, m.z), POSITION_LIMIT_M)


def _global_position(m: Any) -> str | None:
    # integers on the wire (degE7, mm): never NaN, but a lat/lon off the globe is a fault
    if abs(m.lat) > 90 * 10**7 or abs(m.lon) > 180 * 10**7:
        return f"lat/lon {m.lat * 1e-7:g}, {m.lon * 1e-7:g} deg is off the globe"
    return None


def _param_value(m: Any) -> str | None:
    # INT32 parameters travel bytewise in the float, where any bit pattern is a valid integer
    if int(m.param_type) == MAV_PARAM_TYPE_REAL32 and not math.isfinite(m.param_value):
        return f"parameter {m.param_id} is {m.param_value}"
    return None


_CHECKS: dict[str, Callable[[Any], str | None]] = {
    "LOCAL_POSITION_NED": _local_position,
    "ATTITUDE_QUATERNION": _attitude_quaternion,
    "ATTITUDE": _attitude,
    "POSITION_TARGET_LOCAL_NED": _position_target,
    "ATTITUDE_TARGET": _attitude_target,
    "DEBUG_FLOAT_ARRAY": _debug_float_array,
    "ESC_STATUS": _esc_status,
    "HOME_POSITION": _home_position,
    "GLOBAL_POSITION_INT": _global_position,
    "PARAM_VALUE": _param_value,
}


def implausible(msg_type: str, m: Any) -> str | None:
    """Why message ``m`` of type ``msg_type`` cannot be a measurement (a non-finite number,
    a quaternion far from unit norm, a value past its bound above), or None if it is fine.
    Integer-only messages (battery, heartbeat) cannot be non-finite and are not checked."""
    check = _CHECKS.get(msg_type)
    return None if check is None else check(m)
