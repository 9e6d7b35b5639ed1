"""The simulator's flight modes as PX4 modes (docs/architecture.md contract); the encoding and
the names are core's (``voliro_core.mavlink.px4``)."""

from __future__ import annotations

from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.px4 import AutoSubMode, MainMode, encode_custom_mode

from voliro_sim.flight import FlightMode

_MODE_TO_PX4: dict[FlightMode, tuple[int, int]] = {
    FlightMode.IDLE: (MainMode.AUTO, AutoSubMode.LOITER),
    FlightMode.HOLD: (MainMode.AUTO, AutoSubMode.LOITER),
    FlightMode.TAKEOFF: (MainMode.AUTO, AutoSubMode.TAKEOFF),
    FlightMode.LAND: (MainMode.AUTO, AutoSubMode.LAND),
    FlightMode.OFFBOARD: (MainMode.OFFBOARD, 0),
    # PX4 has no on-board trajectory playback: the mode an external component registers
    # (PX4's ROS 2 modes) is the honest slot, so AUTO.MISSION means the uploaded mission only.
    FlightMode.PLAYBACK: (MainMode.AUTO, AutoSubMode.EXTERNAL1),
    FlightMode.MISSION: (MainMode.AUTO, AutoSubMode.MISSION),
    FlightMode.RTL: (MainMode.AUTO, AutoSubMode.RTL),
}


def px4_mode_of(mode: FlightMode) -> tuple[int, int]:
    """(main_mode, sub_mode) of a simulator mode."""
    return _MODE_TO_PX4[mode]


def custom_mode_of(mode: FlightMode) -> int:
    return encode_custom_mode(*_MODE_TO_PX4[mode])


def base_mode_of(mode: FlightMode, armed: bool) -> int:
    """HEARTBEAT base_mode flags as PX4 sets them for its auto and offboard modes."""
    flags = (
        mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
        | mavlink.MAV_MODE_FLAG_AUTO_ENABLED
    )
    if armed:
        flags |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    return int(flags)
