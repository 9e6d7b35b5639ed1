"""PX4's side of the protocol as both ends need it: custom-mode encoding, mode names, the
command constants PX4 defines, and the log-protocol chunk size.

``custom_mode`` is PX4's union ``{uint16 reserved; uint8 main_mode; uint8 sub_mode}``:
``custom_mode = main_mode << 16 | sub_mode << 24`` (px4_custom_mode.h). Mode names follow
one scheme, PX4's ``PX4_CUSTOM_MAIN_MODE_*`` names for main modes and the ``AUTO`` sub mode's
name for the auto modes (AUTO.LOITER is "HOLD", as QGroundControl names it).
"""

from __future__ import annotations

from enum import IntEnum

MAV_AUTOPILOT_PX4 = 12
MAV_TYPE_DODECAROTOR = 29

# MAV_CMD_COMPONENT_ARM_DISARM param2 that forces arming/disarming past the checks (PX4 and
# ArduPilot's magic number).
FORCE_ARM_DISARM_MAGIC = 21196

# LOG_DATA.data is uint8_t[90]: every chunk but a log's last is this long.
LOG_DATA_CHUNK_BYTES = 90


class MainMode(IntEnum):
    """PX4_CUSTOM_MAIN_MODE_* (px4_custom_mode.h)."""

    MANUAL = 1
    ALTCTL = 2
    POSCTL = 3
    AUTO = 4
    ACRO = 5
    OFFBOARD = 6
    STABILIZED = 7
    RATTITUDE = 8


class AutoSubMode(IntEnum):
    """PX4_CUSTOM_SUB_MODE_AUTO_* (px4_custom_mode.h)."""

    READY = 1
    TAKEOFF = 2
    LOITER = 3
    MISSION = 4
    RTL = 5
    LAND = 6
    FOLLOW_TARGET = 8
    PRECLAND = 9
    VTOL_TAKEOFF = 10
    EXTERNAL1 = 11  # the first mode an external component registers (PX4 1.15)


_AUTO_NAMES: dict[AutoSubMode, str] = {
    AutoSubMode.READY: "READY",
    AutoSubMode.TAKEOFF: "TAKEOFF",
    AutoSubMode.LOITER: "HOLD",
    AutoSubMode.MISSION: "MISSION",
    AutoSubMode.RTL: "RTL",
    AutoSubMode.LAND: "LAND",
    AutoSubMode.FOLLOW_TARGET: "FOLLOW_TARGET",
    AutoSubMode.PRECLAND: "PRECLAND",
    AutoSubMode.VTOL_TAKEOFF: "VTOL_TAKEOFF",
    AutoSubMode.EXTERNAL1: "EXTERNAL1",
}


def encode_custom_mode(main_mode: int, sub_mode: int = 0) -> int:
    """HEARTBEAT.custom_mode / MAV_CMD_DO_SET_MODE's param2..3 packed as PX4 packs them."""
    return (main_mode & 0xFF) << 16 | (sub_mode & 0xFF) << 24


def decode_custom_mode(custom_mode: int) -> tuple[int, int]:
    """(main_mode, sub_mode) of a PX4 custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def mode_name(main_mode: int, sub_mode: int = 0) -> str:
    """The mode's name in the one scheme (OFFBOARD, HOLD, TAKEOFF, ...); unknown ones named by
    number (MODE.9, AUTO.7)."""
    if main_mode == MainMode.AUTO:
        try:
            return _AUTO_NAMES[AutoSubMode(sub_mode)]
        except ValueError:
            return f"AUTO.{sub_mode}"
    try:
        return MainMode(main_mode).name
    except ValueError:
        return f"MODE.{main_mode}"


def mode_name_of_custom_mode(custom_mode: int) -> str:
    """The name of a HEARTBEAT.custom_mode (e.g. AUTO.LOITER -> "HOLD")."""
    return mode_name(*decode_custom_mode(custom_mode))


def mode_of_name(name: str) -> tuple[int, int]:
    """(main_mode, sub_mode) of a mode name, the inverse of ``mode_name``; ValueError naming the
    known ones otherwise."""
    key = name.upper()
    for main in MainMode:
        if main is not MainMode.AUTO and main.name == key:
            return int(main), 0
    for sub, sub_name in _AUTO_NAMES.items():
        if sub_name == key:
            return int(MainMode.AUTO), int(sub)
    known = sorted([m.name for m in MainMode if m is not MainMode.AUTO], key=str)
    known += sorted(_AUTO_NAMES.values())
    raise ValueError(f"unknown PX4 mode {name!r}; known: {', '.join(sorted(known))}")


class NavState(IntEnum):
    """vehicle_status.nav_state: PX4's NAVIGATION_STATE_* (msg/versioned/VehicleStatus.msg),
    the mode as the onboard log (and Flight Review's mode colours) know it."""

    MANUAL = 0
    ALTCTL = 1
    POSCTL = 2
    AUTO_MISSION = 3
    AUTO_LOITER = 4
    AUTO_RTL = 5
    ACRO = 10
    DESCEND = 12
    TERMINATION = 13
    OFFBOARD = 14
    STAB = 15
    AUTO_TAKEOFF = 17
    AUTO_LAND = 18
    AUTO_FOLLOW_TARGET = 19
    AUTO_PRECLAND = 20
    AUTO_VTOL_TAKEOFF = 22
    EXTERNAL1 = 23


_MAIN_NAV_STATES: dict[int, NavState] = {
    MainMode.MANUAL: NavState.MANUAL,
    MainMode.ALTCTL: NavState.ALTCTL,
    MainMode.POSCTL: NavState.POSCTL,
    MainMode.ACRO: NavState.ACRO,
    MainMode.OFFBOARD: NavState.OFFBOARD,
    MainMode.STABILIZED: NavState.STAB,
}

# AUTO.READY has no nav state of its own: PX4's commander never reports it (it is AUTO_LOITER
# on the ground), so neither do we.
_AUTO_NAV_STATES: dict[int, NavState] = {
    AutoSubMode.READY: NavState.AUTO_LOITER,
    AutoSubMode.TAKEOFF: NavState.AUTO_TAKEOFF,
    AutoSubMode.LOITER: NavState.AUTO_LOITER,
    AutoSubMode.MISSION: NavState.AUTO_MISSION,
    AutoSubMode.RTL: NavState.AUTO_RTL,
    AutoSubMode.LAND: NavState.AUTO_LAND,
    AutoSubMode.FOLLOW_TARGET: NavState.AUTO_FOLLOW_TARGET,
    AutoSubMode.PRECLAND: NavState.AUTO_PRECLAND,
    AutoSubMode.VTOL_TAKEOFF: NavState.AUTO_VTOL_TAKEOFF,
    AutoSubMode.EXTERNAL1: NavState.EXTERNAL1,
}


def nav_state_of(main_mode: int, sub_mode: int = 0) -> NavState:
    """The vehicle_status.nav_state of a PX4 (main_mode, sub_mode), as PX4's commander maps
    them (the inverse of its get_px4_custom_mode); ValueError for a mode PX4 does not have."""
    table = _AUTO_NAV_STATES if main_mode == MainMode.AUTO else _MAIN_NAV_STATES
    key = sub_mode if main_mode == MainMode.AUTO else main_mode
    try:
        return table[key]
    except KeyError:
        raise ValueError(f"no PX4 nav_state for mode {mode_name(main_mode, sub_mode)}") from None
