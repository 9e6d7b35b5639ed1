"""Field decoding for the tracker: one MAVLink message's units and sentinels -> SI values.

Pure functions of one message (no state): the tracker decides what to keep and when. Units
as on the wire (docs/mavlink.md): battery mV, cA, %, hJ; HOME_POSITION degE7 and mm;
ACTUATOR_OUTPUT_STATUS as the simulator normalises it (rotors 0..1, tilt servos -1..1).
"""

from __future__ import annotations

from typing import Any, NamedTuple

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
