"""One 6-DOF offboard setpoint as PX4 takes it: SET_POSITION_TARGET_LOCAL_NED (position,
velocity, acceleration) + SET_ATTITUDE_TARGET (attitude, body rates), stamped with one time.

The one encoding, used by the link's ``Setpoints`` (from the link's encoder) and by the setpoint
stream process (``offboard.child``, its own encoder)."""

from __future__ import annotations

from typing import Any

from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro
from voliro_core.types import Setpoint

mavlink: Any = voliro

MAV_FRAME_LOCAL_NED = 1
# SET_POSITION_TARGET_LOCAL_NED: use position, velocity, acceleration; the attitude comes from
# SET_ATTITUDE_TARGET, so yaw and yaw rate are ignored here.
POSITION_TARGET_TYPEMASK_YAW_IGNORES = 1024 | 2048
ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE = 64


def link_time_ms(at_s: float, link_start_s: float) -> int:
    """time_boot_ms of a setpoint: our monotonic clock, ms since the link started."""
    return int((at_s - link_start_s) * 1000.0) & 0xFFFFFFFF


def encode_6dof(setpoint: Setpoint, t_ms: int, sysid: int, compid: int) -> list[Any]:
    """The two messages of one 6-DOF setpoint for vehicle (``sysid``, ``compid``), stamped
    ``t_ms``: position, velocity, acceleration in NED; attitude FRD->NED, body rates FRD."""
    p = frames.enu_to_ned(setpoint.position_m)
    v = frames.enu_to_ned(setpoint.velocity_m_s)
    a = frames.enu_to_ned(setpoint.acceleration_m_s2)
    q = frames.quat_enu_flu_to_ned_frd(setpoint.quat_wxyz)
    w = frames.flu_to_frd(setpoint.angular_velocity_rad_s)
    return [
        mavlink.MAVLink_set_position_target_local_ned_message(
            t_ms, sysid, compid, MAV_FRAME_LOCAL_NED, POSITION_TARGET_TYPEMASK_YAW_IGNORES,
            *p, *v, *a, 0.0, 0.0,
        ),
        mavlink.MAVLink_set_attitude_target_message(
            t_ms, sysid, compid, ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, list(q), *w, 0.0
        ),
    ]  # fmt: skip
