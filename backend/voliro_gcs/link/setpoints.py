"""Setpoints: one 6-DOF offboard setpoint as PX4 takes it, SET_POSITION_TARGET_LOCAL_NED
(position, velocity, acceleration) + SET_ATTITUDE_TARGET (attitude, body rates), in one write
(the encoding is ``offboard.encoding``'s, shared with the setpoint stream process)."""

from __future__ import annotations

import time

from voliro_core.types import Setpoint

from voliro_gcs.link.transport import MavlinkTransport
from voliro_gcs.offboard.encoding import encode_6dof, link_time_ms
from voliro_gcs.offboard.trace import SendTrace


class Setpoints:
    """Offboard setpoints over ``transport`` (callable from any thread)."""

    def __init__(self, transport: MavlinkTransport) -> None:
        self.transport = transport
        self.trace: SendTrace | None = None  # benchmarks: the sender's record of the stream

    def send_6dof(self, setpoint: Setpoint, sampled_at_s: float | None = None) -> None:
        """One 6-DOF offboard setpoint, sampled at monotonic ``sampled_at_s`` (default now).
        Both parts in one datagram, stamped with one time (the vehicle may date them by it)."""
        tr = self.transport
        sysid, compid = tr.target()
        at_s = time.monotonic() if sampled_at_s is None else sampled_at_s
        t_ms = link_time_ms(at_s, tr.start_monotonic_s)
        tr.send_together(encode_6dof(setpoint, t_ms, sysid, compid))
        if self.trace is not None:
            self.trace.sent(at_s)
