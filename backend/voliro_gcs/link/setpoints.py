"""Setpoints: one 6-DOF offboard setpoint as PX4 takes it, SET_POSITION_TARGET_LOCAL_NED
(position, velocity, acceleration) + SET_ATTITUDE_TARGET (attitude, body rates), in one write."""

from __future__ import annotations

import time

from voliro_core.mavlink import frames
from voliro_core.types import Setpoint

from voliro_gcs.link.transport import MavlinkTransport, mavlink

MAV_FRAME_LOCAL_NED = 1
# SET_POSITION_TARGET_LOCAL_NED: use position, velocity, acceleration; the attitude comes from
# SET_ATTITUDE_TARGET, so yaw and yaw rate are ignored here.
POSITION_TARGET_TYPEMASK_YAW_IGNORES = 1024 | 2048
ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE = 64


class Setpoints:
    """Offboard setpoints over ``transport`` (callable from any thread)."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport

    def send_6dof(self, setpoint: Setpoint, sampled_at_s: float | None = None) -> None:
        """One 6-DOF offboard setpoint: SET_POSITION_TARGET_LOCAL_NED (position, velocity,
        acceleration, NED) + SET_ATTITUDE_TARGET (attitude FRD->NED, body rates FRD)."""
        tr = self.transport
        sysid, compid = tr.target()
        # time_boot_ms: our monotonic clock (ms since the link started) when it was sampled
        at_s = time.monotonic() if sampled_at_s is None else sampled_at_s
        t_ms = int((at_s - tr.start_monotonic_s) * 1000.0) & 0xFFFFFFFF
        p = frames.enu_to_ned(setpoint.position_m)
        v = frames.enu_to_ned(setpoint.velocity_m_s)
        a = frames.enu_to_ned(setpoint.acceleration_m_s2)
        q = frames.quat_enu_flu_to_ned_frd(setpoint.quat_wxyz)
        w = frames.flu_to_frd(setpoint.angular_velocity_rad_s)
        # Both parts in one datagram, stamped with one time (the vehicle may date them by it).
        tr.send_together([
            mavlink.MAVLink_set_position_target_local_ned_message(
                t_ms, sysid, compid, MAV_FRAME_LOCAL_NED, POSITION_TARGET_TYPEMASK_YAW_IGNORES,
                *p, *v, *a, 0.0, 0.0,
            ),
            mavlink.MAVLink_set_attitude_target_message(
                t_ms, sysid, compid, ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, list(q), *w, 0.0
            ),
        ])  # fmt: skip
