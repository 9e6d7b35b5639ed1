"""The navigator: flies a plan of mission items (AUTO.MISSION), the return plan (AUTO.RTL) and
a go-to (DO_REPOSITION, in AUTO.LOITER), as PX4's ``navigator`` module does for a multicopter.

Items are in the flight software's frames (world ENU, metres from home, the take-off point;
Euler angles ZYX of the FLU body); the MAVLink layer converts them from MISSION_ITEM_INT.
Every move between two items is a rest-to-rest minimum-jerk ``PoseLeg`` from the pose the
vehicle is at to the item's pose, its duration from PX4's speed and acceleration limits
(MPC_XY_CRUISE or a DO_CHANGE_SPEED, MPC_Z_V_AUTO_UP / _DN, MPC_ACC_HOR, MPC_YAWRAUTO_MAX). An
item is reached when its leg has ended and the estimate is within the acceptance radius
(horizontal: the item's or NAV_ACC_RAD; vertical: NAV_MC_ALT_RAD), then held for its hold time.
So the vehicle stops at each waypoint (PX4 may pass through them with a smoothed corner).

Landing is the flight software's: a runner returns ``LAND`` and the flight software lands
(staying in its mode), then tells the runner ``landed()``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
from voliro_core.so3 import quat_from_euler_zyx
from voliro_core.types import Setpoint

from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.profiles import BrakeLeg, PoseLeg, yaw_only
from voliro_sim.physics.layout import FloatArray

# Peak acceleration of the minimum-jerk profile per metre and per 1/T^2: 10 / sqrt(3).
MIN_JERK_PEAK_ACC = 10.0 / math.sqrt(3.0)
MIN_JERK_PEAK_VEL = 1.875
# Nearer than this horizontally, a waypoint without a yaw keeps the heading (PX4's
# MPC_YAW_MODE 0 faces the waypoint; a heading to a point overhead is undefined).
FACE_WAYPOINT_MIN_M = 0.5
# A plan started from a setpoint moving faster than this first brakes to rest (BrakeLeg).
BRAKE_MIN_SPEED_M_S = 0.05
# A runaway plan (DO_JUMP loops of instant items) is cut after this many instant items in one
# control period.
MAX_INSTANT_ITEMS = 64


class NavCommand(IntEnum):
    """MAV_CMD values of the items the navigator executes (MAVLink common.xml)."""

    WAYPOINT = 16
    LOITER_UNLIM = 17
    LOITER_TIME = 19
    RETURN_TO_LAUNCH = 20
    LAND = 21
    TAKEOFF = 22
    DELAY = 93
    CONDITION_DELAY = 112
    DO_JUMP = 177
    DO_CHANGE_SPEED = 178
    VTOL_TAKEOFF = 84
    VTOL_LAND = 85
    # VoliroX's 6-DOF waypoint, in the slot MAVLink leaves to the vehicle (WAYPOINT_USER_1):
    # param1 hold s, param2 roll deg, param3 pitch deg, param4 yaw deg.
    WAYPOINT_6DOF = 31000


_POSITION_ITEMS = (NavCommand.WAYPOINT, NavCommand.WAYPOINT_6DOF, NavCommand.LOITER_UNLIM,
                   NavCommand.LOITER_TIME)
_TAKEOFF_ITEMS = (NavCommand.TAKEOFF, NavCommand.VTOL_TAKEOFF)
_LAND_ITEMS = (NavCommand.LAND, NavCommand.VTOL_LAND)


@dataclass(frozen=True)
class NavItem:
    """One item of a plan. NaN position components mean "where the vehicle is" (a take-off's
    or a land's unset latitude/longitude); NaN yaw means face the direction of travel."""

    command: int
    position_m: FloatArray = field(default_factory=lambda: np.full(3, math.nan))  # ENU
    yaw_rad: float = math.nan  # ENU yaw (0 = east, counter-clockwise)
    roll_rad: float = 0.0  # FLU roll, ZYX Euler (6-DOF waypoints only; else level)
    pitch_rad: float = 0.0
    hold_s: float = 0.0
    acceptance_m: float = 0.0  # <= 0: NAV_ACC_RAD
    speed_m_s: float = -1.0  # DO_CHANGE_SPEED; <= 0: no change
    jump_to: int = -1  # DO_JUMP target and repeat count
    repeat: int = 0
    autocontinue: bool = True


LAND = "LAND"
RTL = "RTL"
NavOutput = Setpoint | str


@dataclass
class _Active:
    index: int
    phase: str  # "pre" (braking, implicit take-off: then the item), "move", "hold", "land"
    leg: PoseLeg | BrakeLeg | None
    target: Setpoint
    hold_until_s: float = math.inf
    acceptance_m: float = 0.0


class PlanRunner:
    """Runs one plan: ``current`` is the item being flown, ``reached`` the last one completed
    (-1 none), ``finished`` after the last. ``step`` gives the setpoint of a control period."""

    def __init__(self, items: list[NavItem], params: ParameterStore) -> None:
        self.items = list(items)
        self.params = params
        self.current = 0
        self.reached = -1
        self.finished = not self.items
        self._active: _Active | None = None
        self._speed_m_s: float | None = None  # DO_CHANGE_SPEED
        self._jumps_done: dict[int, int] = {}
        self._last: Setpoint | None = None
        self._chain = False  # the next item starts where the last one ended (else: ref)

    def set_current(self, seq: int) -> None:
        """MISSION_SET_CURRENT: fly item ``seq`` next (from where the vehicle is)."""
        self.current = seq
        self.finished = seq >= len(self.items)
        self._active = None
        self._chain = False

    def restart(self) -> None:
        """Fly the current item again from where the vehicle is (after a mode change)."""
        self._active = None
        self._chain = False

    @property
    def target(self) -> Setpoint | None:
        """The pose the current item flies to (None before it starts)."""
        return None if self._active is None else self._active.target

    def landed(self) -> None:
        """The flight software has landed the current land item."""
        if self._active is not None and self._active.phase == "land":
            self._complete()

    # ------------------------------------------------------------------ stepping
    def step(self, t: float, est_p: FloatArray, est_q: FloatArray, ref_p: FloatArray,
             ref_q: FloatArray, on_ground: bool,
             ref_v: FloatArray | None = None) -> NavOutput | None:
        """The setpoint at time t, ``LAND`` (land here), ``RTL`` (switch to return), or None
        (on the ground with nothing to fly). ``ref_*``: the pose (and velocity) a fresh start
        begins from."""
        for _ in range(MAX_INSTANT_ITEMS):
            if self.current >= len(self.items):
                self.finished = True
                return self._hold_last(ref_p, ref_q, on_ground)
            a = self._active
            if a is None or a.index != self.current:
                start_p, start_q = ref_p, ref_q
                if self._chain and self._last is not None:
                    start_p, start_q = self._last.position_m, self._last.quat_wxyz
                elif ref_v is not None and float(np.linalg.norm(ref_v)) > BRAKE_MIN_SPEED_M_S:
                    brake = BrakeLeg(t, ref_p, ref_v, ref_q, float(self.params.get("MPC_ACC_HOR")))
                    self._active = _Active(self.current, "pre", brake,
                                           Setpoint.hold(brake.p1.copy(), brake.q1.copy()))
                    continue
                out = self._begin(self.items[self.current], t, start_p, start_q, on_ground)
                if isinstance(out, str) or out is None:
                    return out
                if not isinstance(out, _Active):
                    continue  # an instant item, done
                a = self._active = out
            if a.phase in ("pre", "move"):
                assert a.leg is not None
                if t < a.leg.end_s:
                    return a.leg.sample(t)
                if a.phase == "pre":  # stopped, or taken off: now the item itself
                    self._active = None
                    self._last = a.target
                    self._chain = True
                    continue
                if not self._within(a, est_p):
                    return a.target
                if self.items[a.index].command in _LAND_ITEMS:
                    a.phase = "land"
                    return LAND
                a.phase = "hold"
                a.hold_until_s = t + self._hold_s(self.items[a.index])
            if a.phase == "hold":
                if t < a.hold_until_s:
                    return a.target
                self._complete()
                continue
            if a.phase == "land":
                return LAND
        return self._hold_last(ref_p, ref_q, on_ground)

    def _hold_last(self, ref_p: FloatArray, ref_q: FloatArray,
                   on_ground: bool) -> Setpoint | None:
        """Where a finished (or runaway) plan holds: its last item's pose; in the air with no
        pose flown yet (only instant items), where the vehicle is."""
        if self._last is None and not on_ground:
            self._last = Setpoint.hold(np.array(ref_p, dtype=np.float64),
                                       np.array(ref_q, dtype=np.float64))
        return self._last

    def _complete(self) -> None:
        a = self._active
        if a is not None:
            self._last = a.target
        self.reached = self.current
        self.current += 1
        self.finished = self.current >= len(self.items)
        self._active = None
        self._chain = True

    def _hold_s(self, item: NavItem) -> float:
        if item.command == NavCommand.LOITER_UNLIM:
            return math.inf
        return max(0.0, item.hold_s) if math.isfinite(item.hold_s) else 0.0

    def _within(self, a: _Active, est_p: FloatArray) -> bool:
        d = a.target.position_m - est_p
        horizontal = math.hypot(float(d[0]), float(d[1]))
        vertical = abs(float(d[2]))
        return horizontal <= a.acceptance_m and vertical <= float(
            self.params.get("NAV_MC_ALT_RAD"))

    def _begin(self, item: NavItem, t: float, p0: FloatArray, q0: FloatArray,
               on_ground: bool) -> _Active | str | bool | None:
        """Start an item: its _Active, LAND / RTL, None (nothing to do on the ground), or True
        for an instant item (already completed)."""
        cmd = item.command
        if cmd == NavCommand.DO_CHANGE_SPEED:
            if math.isfinite(item.speed_m_s) and item.speed_m_s > 0.0:
                self._speed_m_s = item.speed_m_s
            self._instant()
            return True
        if cmd == NavCommand.DO_JUMP:
            done = self._jumps_done.get(self.current, 0)
            if 0 <= item.jump_to < len(self.items) and done < item.repeat:
                self._jumps_done[self.current] = done + 1
                self.reached = self.current
                self.current = item.jump_to
                self._active = None
            else:
                self._instant()
            return True
        if cmd == NavCommand.RETURN_TO_LAUNCH:
            self._complete()
            return RTL
        if cmd in _TAKEOFF_ITEMS:
            target_p = np.array(p0, dtype=np.float64)
            alt = float(item.position_m[2])
            target_p[2] = alt if math.isfinite(alt) else float(self.params.get("MIS_TAKEOFF_ALT"))
            return self._move(item, t, p0, q0, target_p, yaw_only(q0), "move",
                              speed_m_s=float(self.params.get("MPC_TKO_SPEED")))
        if on_ground:
            if cmd in _LAND_ITEMS:
                self._instant()
                return True
            if cmd in _POSITION_ITEMS or cmd in (NavCommand.DELAY, NavCommand.CONDITION_DELAY):
                # PX4 takes off to MIS_TAKEOFF_ALT first when a mission starts on the ground.
                target_p = np.array(p0, dtype=np.float64)
                target_p[2] = float(self.params.get("MIS_TAKEOFF_ALT"))
                return self._move(item, t, p0, q0, target_p, yaw_only(q0), "pre",
                                  speed_m_s=float(self.params.get("MPC_TKO_SPEED")))
        if cmd in _LAND_ITEMS:
            target_p = _fill(item.position_m, p0)
            target_p[2] = float(p0[2])  # fly over the spot, then land
            return self._move(item, t, p0, q0, target_p, self._attitude(item, p0, q0, target_p),
                              "move" if float(np.linalg.norm(target_p - p0)) > 1e-3 else "land")
        if cmd in (NavCommand.DELAY, NavCommand.CONDITION_DELAY):
            hold = Setpoint.hold(np.array(p0, dtype=np.float64), np.array(q0, dtype=np.float64))
            delay = item.hold_s if math.isfinite(item.hold_s) and item.hold_s > 0 else 0.0
            return _Active(self.current, "hold", None, hold, hold_until_s=t + delay)
        if cmd in _POSITION_ITEMS:
            target_p = _fill(item.position_m, p0)
            return self._move(item, t, p0, q0, target_p, self._attitude(item, p0, q0, target_p),
                              "move")
        # Any other stored item (camera, gimbal, ROI ...) has no effect on VoliroX.
        self._instant()
        return True

    def _instant(self) -> None:
        self.reached = self.current
        self.current += 1
        self.finished = self.current >= len(self.items)
        self._active = None

    def _attitude(self, item: NavItem, p0: FloatArray, q0: FloatArray,
                  target_p: FloatArray) -> FloatArray:
        yaw = item.yaw_rad
        if not math.isfinite(yaw):
            d = target_p - p0
            if math.hypot(float(d[0]), float(d[1])) > FACE_WAYPOINT_MIN_M:
                yaw = math.atan2(float(d[1]), float(d[0]))
            else:
                w, _, _, z = yaw_only(q0)
                yaw = 2.0 * math.atan2(float(z), float(w))
        roll = item.roll_rad if math.isfinite(item.roll_rad) else 0.0
        pitch = item.pitch_rad if math.isfinite(item.pitch_rad) else 0.0
        return quat_from_euler_zyx(roll, pitch, yaw)

    def _move(self, item: NavItem, t: float, p0: FloatArray, q0: FloatArray,
              p1: FloatArray, q1: FloatArray, phase: str,
              speed_m_s: float | None = None) -> _Active:
        leg = PoseLeg(t, p0, q0, p1, q1, 1e9, math.radians(float(
            self.params.get("MPC_YAWRAUTO_MAX"))) or 1e-3,
            min_duration_s=self._leg_duration_s(p0, p1, speed_m_s))
        acceptance = item.acceptance_m if item.acceptance_m > 0.0 else float(
            self.params.get("NAV_ACC_RAD"))
        target = Setpoint.hold(leg.p1.copy(), leg.q1.copy())
        return _Active(self.current, phase, leg, target, acceptance_m=acceptance)

    def _leg_duration_s(self, p0: FloatArray, p1: FloatArray, speed_m_s: float | None) -> float:
        """Shortest minimum-jerk duration within the horizontal speed (cruise, or the given one),
        the vertical speeds and the horizontal acceleration limit."""
        d = np.asarray(p1, dtype=np.float64) - np.asarray(p0, dtype=np.float64)
        dxy = math.hypot(float(d[0]), float(d[1]))
        dz = float(d[2])
        v_xy = speed_m_s if speed_m_s is not None else (
            self._speed_m_s or float(self.params.get("MPC_XY_CRUISE")))
        v_z = speed_m_s if speed_m_s is not None else float(
            self.params.get("MPC_Z_V_AUTO_UP" if dz > 0 else "MPC_Z_V_AUTO_DN"))
        acc = float(self.params.get("MPC_ACC_HOR"))
        return max(0.5, MIN_JERK_PEAK_VEL * dxy / v_xy, MIN_JERK_PEAK_VEL * abs(dz) / v_z,
                   math.sqrt(MIN_JERK_PEAK_ACC * math.sqrt(dxy * dxy + dz * dz) / acc))


def _fill(position_m: FloatArray, current_m: FloatArray) -> FloatArray:
    """The item's position with its NaN components taken from the current position."""
    p = np.array(position_m, dtype=np.float64)
    mask = ~np.isfinite(p)
    p[mask] = np.asarray(current_m, dtype=np.float64)[mask]
    return p


def rtl_plan(params: ParameterStore, position_m: FloatArray,
             rally_points_m: list[FloatArray]) -> list[NavItem]:
    """PX4's multicopter return (RTL_TYPE 0): climb to RTL_RETURN_ALT if below it, fly to the
    closest of home (the ENU origin) and the rally points, descend to RTL_DESCEND_ALT, wait
    RTL_LAND_DELAY (-1: stay), land."""
    p = np.asarray(position_m, dtype=np.float64)
    home = np.zeros(3)
    dest = min([home, *rally_points_m],
               key=lambda r: math.hypot(float(r[0] - p[0]), float(r[1] - p[1])))
    return_alt = max(float(p[2]), float(params.get("RTL_RETURN_ALT")))
    descend_alt = min(return_alt, float(params.get("RTL_DESCEND_ALT")))
    delay = float(params.get("RTL_LAND_DELAY"))
    items = [
        NavItem(NavCommand.WAYPOINT, np.array([p[0], p[1], return_alt]), yaw_rad=math.nan),
        NavItem(NavCommand.WAYPOINT, np.array([dest[0], dest[1], return_alt])),
        NavItem(NavCommand.WAYPOINT, np.array([dest[0], dest[1], descend_alt])),
    ]
    if delay < 0.0:
        items.append(NavItem(NavCommand.LOITER_UNLIM, np.array([dest[0], dest[1], descend_alt])))
    else:
        if delay > 0.0:
            items.append(NavItem(NavCommand.LOITER_TIME,
                                 np.array([dest[0], dest[1], descend_alt]), hold_s=delay))
        items.append(NavItem(NavCommand.LAND, np.array([dest[0], dest[1], math.nan])))
    return items


def goto_plan(position_m: FloatArray, yaw_rad: float) -> list[NavItem]:
    """DO_REPOSITION: fly to the point and hold there (PX4 AUTO.LOITER)."""
    return [NavItem(NavCommand.LOITER_UNLIM, np.asarray(position_m, dtype=np.float64),
                    yaw_rad=yaw_rad)]


class Navigator:
    """The plans of the automatic modes: the uploaded mission (its progress survives mode
    changes, as PX4's), the return started by RTL and the go-to of a reposition; the rally
    points RTL may return to."""

    def __init__(self, params: ParameterStore) -> None:
        self.params = params
        self.mission = PlanRunner([], params)
        self.rally_points_m: list[FloatArray] = []
        self.rtl: PlanRunner | None = None
        self.goto: PlanRunner | None = None

    def load_mission(self, items: list[NavItem], current: int = 0) -> None:
        self.mission = PlanRunner(items, self.params)
        if 0 < current < len(items):
            self.mission.set_current(current)

    def start_rtl(self, position_m: FloatArray) -> None:
        self.rtl = PlanRunner(rtl_plan(self.params, position_m, self.rally_points_m),
                              self.params)

    def start_goto(self, position_m: FloatArray, yaw_rad: float) -> None:
        self.goto = PlanRunner(goto_plan(position_m, yaw_rad), self.params)
