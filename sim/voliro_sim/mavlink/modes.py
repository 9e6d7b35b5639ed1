"""PX4 custom-mode encoding of the simulator's flight modes (docs/architecture.md contract).

PX4's ``custom_mode`` is a union ``{uint16 reserved; uint8 main_mode; uint8 sub_mode}``:
``custom_mode = main_mode << 16 | sub_mode << 24`` (px4_custom_mode.h).
"""

from __future__ import annotations

from voliro_core.mavlink.dialect import voliro as mavlink

from voliro_sim.flight import FlightMode

# PX4_CUSTOM_MAIN_MODE_*
MAIN_MANUAL = 1
MAIN_ALTCTL = 2
MAIN_POSCTL = 3
MAIN_AUTO = 4
MAIN_ACRO = 5
MAIN_OFFBOARD = 6
MAIN_STABILIZED = 7
# PX4_CUSTOM_SUB_MODE_AUTO_*
SUB_AUTO_READY = 1
SUB_AUTO_TAKEOFF = 2
SUB_AUTO_LOITER = 3
SUB_AUTO_MISSION = 4
SUB_AUTO_RTL = 5
SUB_AUTO_LAND = 6

_MODE_TO_PX4: dict[FlightMode, tuple[int, int]] = {
    FlightMode.IDLE: (MAIN_AUTO, SUB_AUTO_LOITER),
    FlightMode.HOLD: (MAIN_AUTO, SUB_AUTO_LOITER),
    FlightMode.TAKEOFF: (MAIN_AUTO, SUB_AUTO_TAKEOFF),
    FlightMode.LAND: (MAIN_AUTO, SUB_AUTO_LAND),
    FlightMode.OFFBOARD: (MAIN_OFFBOARD, 0),
    FlightMode.PLAYBACK: (MAIN_AUTO, SUB_AUTO_MISSION),
}

PX4_MODE_NAMES: dict[tuple[int, int], str] = {
    (MAIN_MANUAL, 0): "MANUAL",
    (MAIN_ALTCTL, 0): "ALTCTL",
    (MAIN_POSCTL, 0): "POSCTL",
    (MAIN_AUTO, SUB_AUTO_READY): "AUTO.READY",
    (MAIN_AUTO, SUB_AUTO_TAKEOFF): "AUTO.TAKEOFF",
    (MAIN_AUTO, SUB_AUTO_LOITER): "AUTO.LOITER",
    (MAIN_AUTO, SUB_AUTO_MISSION): "AUTO.MISSION",
    (MAIN_AUTO, SUB_AUTO_RTL): "AUTO.RTL",
    (MAIN_AUTO, SUB_AUTO_LAND): "AUTO.LAND",
    (MAIN_ACRO, 0): "ACRO",
    (MAIN_OFFBOARD, 0): "OFFBOARD",
    (MAIN_STABILIZED, 0): "STABILIZED",
}


def encode_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    return (main_mode & 0xFF) << 16 | (sub_mode & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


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


def mode_name(main_mode: int, sub_mode: int) -> str:
    return PX4_MODE_NAMES.get((main_mode, sub_mode), f"main {main_mode} sub {sub_mode}")
