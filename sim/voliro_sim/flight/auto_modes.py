"""The navigator's modes of the flight software: AUTO.MISSION, AUTO.RTL, the go-to of
DO_REPOSITION (in HOLD), and the geofence check with its breach action (GF_ACTION).

A mixin of ``FlightSoftware`` (its methods take the flight software as ``self``); the plans
themselves are ``flight.navigator``'s, the fence test ``flight.geofence``'s.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.geofence import Fence, FenceAction, breach
from voliro_sim.flight.modes import (
    ACCEPTED,
    SEVERITY_CRITICAL,
    SEVERITY_INFO,
    CommandResult,
    FlightMode,
)
from voliro_sim.flight.navigator import LAND, RTL, Navigator, NavItem, PlanRunner
from voliro_sim.physics.layout import FloatArray

if TYPE_CHECKING:
    from voliro_sim.flight.firmware import FlightSoftware


class AutoModes:
    """Mission, return, go-to and geofence of a ``FlightSoftware``, part of it: they work on
    its mode state (legs, descent, hold setpoint) as its own methods do."""

    def __init__(self, fsw: FlightSoftware) -> None:
        self.fsw = fsw
        self.nav = Navigator(fsw.params)
        self.fence = Fence()
        self.landing = False  # a mission's or a return's land item is landing
        self._fence_breached = False

    def reset(self) -> None:
        """Another mode took over: no go-to, no navigator landing."""
        self.landing = False
        self.nav.goto = None

    def load_mission(self, items: list[NavItem], current: int = 0) -> None:
        """A new uploaded mission; flying it in MISSION mode goes on with the new one (PX4)."""
        fw = self.fsw
        self.nav.load_mission(items, current)
        if fw.mode == FlightMode.MISSION:
            self.landing = False

    def set_mission_current(self, seq: int) -> CommandResult:
        fw = self.fsw
        mission = self.nav.mission
        if not 0 <= seq < len(mission.items):
            return fw._refuse(f"Mission item {seq} is not in the mission "
                                f"({len(mission.items)} items)")
        mission.set_current(seq)
        self.landing = False
        return ACCEPTED

    def start_mission(self) -> CommandResult:
        """AUTO.MISSION: flies the mission from its current item (from the start once it is
        finished); armed on the ground, its take-off item takes off. Disarmed, the mode is set
        and the mission starts with the arming."""
        fw = self.fsw
        mission = self.nav.mission
        if not mission.items:
            return fw._refuse("Mission denied: no mission uploaded")
        if fw._crashed:
            return fw._refuse("Mission denied: vehicle crashed")
        if mission.finished:
            mission.set_current(0)
        mission.restart()
        self._leave_for_navigator()
        fw.mode = FlightMode.MISSION
        fw.say(SEVERITY_INFO, f"Mission: item {mission.current} of {len(mission.items)}")
        return ACCEPTED

    def return_to_launch(self) -> CommandResult:
        fw = self.fsw
        if not fw.armed or not fw.airborne:
            return fw._refuse("Return denied: vehicle is not flying")
        est = fw._require_est()
        self._leave_for_navigator()
        self.nav.start_rtl(fw._reference_pose(est)[0])
        fw.mode = FlightMode.RTL
        fw.say(SEVERITY_INFO, "Returning")
        return ACCEPTED

    def goto(self, position_m: FloatArray,
             yaw_rad: float = math.nan) -> CommandResult:
        """DO_REPOSITION: fly to an ENU position (NaN components: keep) and hold there, in HOLD
        (PX4's AUTO.LOITER)."""
        fw = self.fsw
        if not fw.armed or not fw.airborne:
            return fw._refuse("Reposition denied: vehicle is not flying")
        self._leave_for_navigator()
        fw._hold_sp = None
        self.nav.start_goto(position_m, yaw_rad)
        fw.mode = FlightMode.HOLD
        return ACCEPTED

    def load_rally_points(self, points_m: list[FloatArray]) -> None:
        self.nav.rally_points_m = [np.asarray(p, dtype=np.float64) for p in points_m]

    def load_fence(self, fence: Fence) -> None:
        self.fence = fence
        self._fence_breached = False

    def _leave_for_navigator(self) -> None:
        fw = self.fsw
        fw._traj = None
        fw._leg = None
        fw._descent = None
        self.landing = False
        fw._obl_hold_since_s = None
        self.nav.goto = None

    def nav_setpoint(self, runner: PlanRunner | None, t: float) -> Setpoint | None:
        """A plan's setpoint; its land items land through the LAND machinery."""
        fw = self.fsw
        if runner is None:
            return None
        if self.landing:
            sp = fw._land_setpoint(t)
            if not fw.armed:
                runner.landed()
            return sp
        est = fw._require_est()
        ref_p, ref_q = fw._reference_pose(est)
        sp = fw.status.setpoint  # the reference's velocity: the setpoint's, or the vehicle's
        ref_v = sp.velocity_m_s if sp is not None and np.array_equal(sp.position_m, ref_p) \
            else est.velocity_m_s
        out = runner.step(t, est.position_m, est.quat_wxyz, ref_p, ref_q, fw._on_ground, ref_v)
        if out == LAND:
            fw._start_descent(runner.target)  # over the item's spot, where its leg ended
            self.landing = True
            return fw._land_setpoint(t)
        if out == RTL:
            if self.return_to_launch().accepted:
                return fw._mode_setpoint()
            fw._enter_hold()
            return fw._hold_sp
        return out if isinstance(out, Setpoint) else None

    def geofence(self, est: KinematicState) -> None:
        """PX4's geofence check: the breach action once per breach, while flying."""
        fw = self.fsw
        if not fw.armed or not fw.airborne:
            self._fence_breached = False
            return
        reason = breach(self.fence, fw.params, est.position_m)
        if reason is None:
            self._fence_breached = False
            return
        if self._fence_breached:
            return
        self._fence_breached = True
        action = int(fw.params.get("GF_ACTION"))
        if (action, fw.mode) in ((FenceAction.RETURN, FlightMode.RTL),
                                 (FenceAction.LAND, FlightMode.LAND)):
            return  # already doing what a breach asks
        if action == FenceAction.NONE:
            return
        fw.say(SEVERITY_CRITICAL, f"Geofence breached: {reason}")
        if action == FenceAction.HOLD:
            fw._enter_hold()
        elif action == FenceAction.RETURN:
            if not self.return_to_launch().accepted:
                fw._enter_hold()
        elif action == FenceAction.TERMINATE:
            fw._disarm("Geofence: flight termination", SEVERITY_CRITICAL)
        elif action == FenceAction.LAND and fw.mode != FlightMode.LAND:
            fw.land()
