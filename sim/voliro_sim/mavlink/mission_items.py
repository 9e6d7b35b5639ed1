"""Mission items as PX4 takes them (sim/voliro_sim/mavlink/mission.py's transfers store them):
which commands and frames PX4 parses, the stored MISSION_ITEM_INT form, and the conversion to
the flight software's plan (navigator items, fence, rally points) in ENU metres around home,
through PX4's flat-earth projection (``voliro_core.mavlink.frames``). docs/mavlink.md
"Missions".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink

from voliro_sim.flight.geofence import Circle, Fence
from voliro_sim.flight.navigator import NavCommand, NavItem

if TYPE_CHECKING:
    from voliro_sim.mavlink.telemetry import Home

GLOBAL_FRAMES = {mavlink.MAV_FRAME_GLOBAL: False, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: True}
GLOBAL_INT_FRAMES = {mavlink.MAV_FRAME_GLOBAL_INT: False,
                      mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True}
# PX4's parse_mavlink_mission_item: commands with a global position ...
_GLOBAL_COMMANDS = {
    mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_UNLIM, mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_TAKEOFF, mavlink.MAV_CMD_NAV_LOITER_TO_ALT,
    mavlink.MAV_CMD_NAV_ROI, mavlink.MAV_CMD_DO_SET_ROI, mavlink.MAV_CMD_DO_SET_ROI_LOCATION,
    mavlink.MAV_CMD_NAV_VTOL_TAKEOFF, mavlink.MAV_CMD_NAV_VTOL_LAND,
    mavlink.MAV_CMD_CONDITION_GATE, mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    mavlink.MAV_CMD_NAV_RALLY_POINT,
    NavCommand.WAYPOINT_6DOF,  # VoliroX's 6-DOF waypoint (not PX4's)
}
# ... and without one (MAV_FRAME_MISSION).
_MISSION_FRAME_COMMANDS = {
    mavlink.MAV_CMD_DO_JUMP, mavlink.MAV_CMD_NAV_ROI, mavlink.MAV_CMD_DO_SET_ROI,
    mavlink.MAV_CMD_DO_WINCH, mavlink.MAV_CMD_DO_GRIPPER, mavlink.MAV_CMD_DO_CHANGE_SPEED,
    mavlink.MAV_CMD_DO_SET_HOME, mavlink.MAV_CMD_DO_LAND_START, mavlink.MAV_CMD_DO_TRIGGER_CONTROL,
    mavlink.MAV_CMD_DO_DIGICAM_CONTROL, mavlink.MAV_CMD_DO_MOUNT_CONFIGURE,
    mavlink.MAV_CMD_DO_MOUNT_CONTROL, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
    mavlink.MAV_CMD_SET_CAMERA_FOCUS, mavlink.MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE,
    mavlink.MAV_CMD_IMAGE_START_CAPTURE, mavlink.MAV_CMD_IMAGE_STOP_CAPTURE,
    mavlink.MAV_CMD_VIDEO_START_CAPTURE, mavlink.MAV_CMD_VIDEO_STOP_CAPTURE,
    mavlink.MAV_CMD_DO_CONTROL_VIDEO, mavlink.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    mavlink.MAV_CMD_OBLIQUE_SURVEY, mavlink.MAV_CMD_DO_SET_CAM_TRIGG_INTERVAL,
    mavlink.MAV_CMD_SET_CAMERA_MODE, mavlink.MAV_CMD_DO_VTOL_TRANSITION,
    mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
    mavlink.MAV_CMD_DO_SET_ROI_WPNEXT_OFFSET, mavlink.MAV_CMD_DO_SET_ROI_NONE,
    mavlink.MAV_CMD_CONDITION_DELAY, mavlink.MAV_CMD_CONDITION_DISTANCE,
    mavlink.MAV_CMD_DO_SET_ACTUATOR,
}
# Items a mission must not hold (PX4's "wrong client" hardening).
_NOT_IN_MISSION = {
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
    mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, mavlink.MAV_CMD_NAV_RALLY_POINT,
}


@dataclass(frozen=True)
class StoredItem:
    """A mission item as received, in the MISSION_ITEM_INT form (x, y degE7 for global
    frames, which are kept as their _INT variants)."""

    frame: int
    command: int
    autocontinue: int
    params: tuple[float, float, float, float]
    x: int
    y: int
    z: float
    current: int = 0


def local_of_global(home: Home, lat_deg: float, lon_deg: float, alt_m: float,
                    relative: bool) -> np.ndarray:
    """World ENU (m from home) of a global position; NaN latitude/longitude or altitude keep
    NaN (the flight software reads "where the vehicle is")."""
    out = np.full(3, math.nan)
    if math.isfinite(lat_deg) and math.isfinite(lon_deg):
        n, e, _ = frames.global_to_local_ned(lat_deg, lon_deg, home.alt_amsl_m, home.lat_deg,
                                             home.lon_deg, home.alt_amsl_m)
        out[0], out[1] = e, n
    if math.isfinite(alt_m):
        out[2] = alt_m if relative else alt_m - home.alt_amsl_m
    return out


def _yaw_enu(yaw_ned_deg: float) -> float:
    """A mission yaw (deg, NED heading) as ENU yaw (rad); NaN stays NaN."""
    return math.pi / 2 - math.radians(yaw_ned_deg) if math.isfinite(yaw_ned_deg) else math.nan


def parse_item(msg: Any, int_mode: bool) -> tuple[StoredItem | None, int]:
    """A MISSION_ITEM(_INT) as PX4's parse_mavlink_mission_item takes it: the stored item and
    MAV_MISSION_ACCEPTED, or None and PX4's error."""
    frame, command = int(msg.frame), int(msg.command)
    params = (float(msg.param1), float(msg.param2), float(msg.param3), float(msg.param4))
    if frame in GLOBAL_INT_FRAMES or frame in GLOBAL_FRAMES:
        if command not in _GLOBAL_COMMANDS:
            return None, mavlink.MAV_MISSION_UNSUPPORTED
        if frame in GLOBAL_FRAMES:  # kept in the _INT form
            frame = (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if GLOBAL_FRAMES[frame]
                     else mavlink.MAV_FRAME_GLOBAL_INT)
        if int_mode:  # MISSION_ITEM_INT: degE7 whatever the frame says (PX4)
            x, y = int(msg.x), int(msg.y)
        elif math.isfinite(msg.x) and math.isfinite(msg.y):  # legacy: degrees as floats
            x, y = round(float(msg.x) * 1e7), round(float(msg.y) * 1e7)
        else:
            return None, mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (-900_000_000 <= x <= 900_000_000):
            return None, mavlink.MAV_MISSION_INVALID_PARAM5_X
        if not (-1_800_000_000 <= y <= 1_800_000_000):
            return None, mavlink.MAV_MISSION_INVALID_PARAM6_Y
    elif frame == mavlink.MAV_FRAME_MISSION:
        if command not in _MISSION_FRAME_COMMANDS:
            return None, mavlink.MAV_MISSION_UNSUPPORTED
        x, y = (int(msg.x), int(msg.y)) if int_mode else (
            round(float(msg.x)) if math.isfinite(msg.x) else 0,
            round(float(msg.y)) if math.isfinite(msg.y) else 0)
    else:
        return None, mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    return StoredItem(frame, command, int(msg.autocontinue), params, x, y, float(msg.z),
                      int(msg.current)), mavlink.MAV_MISSION_ACCEPTED

def check_item(item: StoredItem, mission_type: int) -> int:
    """PX4's checks of an item for the plan it goes in."""
    if mission_type == mavlink.MAV_MISSION_TYPE_MISSION and item.command in _NOT_IN_MISSION:
        return int(mavlink.MAV_MISSION_ERROR)
    if mission_type == mavlink.MAV_MISSION_TYPE_FENCE and item.command in (
            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION) and item.params[0] < 2.5:
        return int(mavlink.MAV_MISSION_ERROR)  # PX4: "Fence: too few vertices"
    return int(mavlink.MAV_MISSION_ACCEPTED)


def position_of(it: StoredItem, home: Home) -> np.ndarray:
    relative = GLOBAL_INT_FRAMES.get(it.frame, True)
    lat, lon = it.x * 1e-7, it.y * 1e-7
    if it.x == 0 and it.y == 0:
        lat = lon = math.nan  # unset: where the vehicle is (PX4 for take-off and land)
    return local_of_global(home, lat, lon, it.z, relative)


def nav_item(it: StoredItem, home: Home) -> NavItem:
    """A stored item in the flight software's frames (docs/mavlink.md "Missions")."""
    p1, p2, p3, p4 = it.params
    cmd = it.command
    if it.frame == mavlink.MAV_FRAME_MISSION:
        if cmd == mavlink.MAV_CMD_DO_JUMP:
            return NavItem(cmd, jump_to=int(p1), repeat=int(p2))
        if cmd == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            return NavItem(cmd, speed_m_s=p2)
        if cmd in (mavlink.MAV_CMD_NAV_DELAY, mavlink.MAV_CMD_CONDITION_DELAY):
            return NavItem(cmd, hold_s=p1)
        return NavItem(cmd)
    pos = position_of(it, home)
    if cmd == NavCommand.WAYPOINT_6DOF:
        # VoliroX 6-DOF waypoint: param2 roll, param3 pitch (deg, NED/FRD as MAVLink angles;
        # FLU pitch is the negated FRD pitch), param4 yaw.
        return NavItem(cmd, pos, yaw_rad=_yaw_enu(p4), roll_rad=math.radians(_finite(p2)),
                       pitch_rad=-math.radians(_finite(p3)), hold_s=p1)
    if cmd == mavlink.MAV_CMD_NAV_WAYPOINT:
        return NavItem(cmd, pos, yaw_rad=_yaw_enu(p4), hold_s=p1, acceptance_m=_finite(p2))
    if cmd == mavlink.MAV_CMD_NAV_LOITER_TIME:
        return NavItem(cmd, pos, yaw_rad=_yaw_enu(p4), hold_s=p1)
    return NavItem(cmd, pos, yaw_rad=_yaw_enu(p4))


def _finite(v: float) -> float:
    return v if math.isfinite(v) else 0.0


def fence_of(items: list[StoredItem], home: Home) -> Fence | str:
    """The fence items as a Fence: polygons as runs of param1 vertices, circles of radius
    param1; a reason if a polygon is cut short."""
    incl_p: list[np.ndarray] = []
    excl_p: list[np.ndarray] = []
    incl_c: list[Circle] = []
    excl_c: list[Circle] = []
    i = 0
    while i < len(items):
        it = items[i]
        cmd = it.command
        if cmd in (mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                   mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
            n = int(it.params[0] + 0.5)
            run = items[i:i + n]
            if len(run) < n or any(r.command != cmd for r in run):
                return f"Fence: polygon at item {i} has fewer than its {n} vertices"
            poly = np.array([position_of(r, home)[:2] for r in run])
            (incl_p if cmd == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
             else excl_p).append(poly)
            i += n
            continue
        if cmd in (mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                   mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            c = position_of(it, home)
            circle = Circle(float(c[0]), float(c[1]), float(it.params[0]))
            (incl_c if cmd == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION else excl_c).append(
                circle)
        i += 1  # a return point (or anything else PX4 stores) has no fence effect here
    return Fence(tuple(incl_p), tuple(excl_p), tuple(incl_c), tuple(excl_c))
