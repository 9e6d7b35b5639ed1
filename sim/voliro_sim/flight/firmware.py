"""The flight software as firmware runs it: modes, arming checks, failsafes, the control loop.

Every control period (``SimConfig.control_rate_hz``, 250 Hz by default) ``update`` takes the
state estimate and the measured tilt angles and returns the actuator commands:

    failsafes -> mode logic -> setpoint -> leash -> control law (``flight.control_law``:
    controller (eq. f_d) + integral action -> allocation) -> rotor speeds and tilt commands

The allocator is the control law's, injected through the constructor or chosen by VX_ALLOC
(the paper's ``SingularityHandlingAllocator`` by default); VX_ALLOC changes are refused while
armed (an allocator swapped mid-flight would restart from a different tilt plan).

Failsafes, as PX4: offboard setpoints older than COM_OF_LOSS_T -> hold, and after
VX_OBL_HOLD_T -> land; battery below BAT_LOW_THR -> warning, below BAT_CRIT_THR -> land; a
crash -> motors stopped. Landing ends with auto-disarm after COM_DISARM_LAND on the ground.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_rot, rotation_angle_rad
from voliro_core.trajectory import Trajectory, TrajectorySamples
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.allocator_choice import FlightAllocator
from voliro_sim.flight.auto_modes import AutoModes
from voliro_sim.flight.control_law import ActuatorCommand, ControlLaw
from voliro_sim.flight.modes import (
    ACCEPTED,
    SEVERITY_CRITICAL,
    SEVERITY_EMERGENCY,
    SEVERITY_INFO,
    CommandResult,
    FlightMode,
)
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.profiles import Descent, PoseLeg, leash, yaw_only
from voliro_sim.physics.layout import FloatArray

# Rotor thrust when armed on the ground, fraction of full (PX4 spins armed motors at idle).
IDLE_THRUST_FRACTION = 0.05
# Land detector: body origin within this height of the floor and slower than LANDED_SPEED.
LANDED_HEIGHT_M = 0.03
LANDED_SPEED_M_S = 0.2
# Arming check: tilt of the estimate beyond this means the vehicle is not standing on its gear.
ARMING_MAX_TILT_DEG = 10.0
# Transfer to a trajectory's start pose (PLAYBACK): speed and rate limits of the leg.
TRANSFER_SPEED_M_S = 0.5
TRANSFER_RATE_RAD_S = 0.5
# A trajectory farther than this from the current pose gets a transfer leg first.
TRANSFER_POS_TOL_M = 0.05
TRANSFER_ATT_TOL_RAD = math.radians(3.0)
# Setpoint leash: the setpoint used for control stays within these of the estimate (the
# reported setpoint is the requested one). 0.15 m at k_p = 49 is 7 m/s^2 of demand; 0.1 rad of
# attitude error turns the body at about k_R / k_omega x 0.1 = 0.75 rad/s, which the
# rate-limited tilt arms (4 rad/s) can follow; beyond, they could not and thrust is lost.
LEASH_POS_M = 0.15
LEASH_ATT_RAD = 0.1
# Landing: the descent setpoint stops this far below the floor (keeps the vehicle pressed
# down until the land detector cuts the motors, without asking for a large downward force).
LAND_FLOOR_M = -0.1
# Offboard: a streamed setpoint is carried forward from the time it is valid at to each
# control period by its own velocity, acceleration and body rates, so the 250 Hz stream and the
# 250 Hz loop, which are not phase-locked, do not beat (0 or 2 setpoints per period would
# make the reference a jittered staircase). Never further than five periods of the slowest
# stream docs/mavlink.md allows (50 Hz): that bridges a sender starved for up to 100 ms (a
# ground-station thread waiting for the GIL), while a stalled stream is held, not flown on.
OFFBOARD_EXTRAPOLATION_MAX_S = 5.0 / 50.0


@dataclass
class FirmwareStatus:
    """What the flight software reports besides the actuator commands."""

    setpoint: Setpoint | None = None
    desired_wrench_b: FloatArray = field(default_factory=lambda: np.zeros(6))
    alpha_cmd_rad: FloatArray = field(default_factory=lambda: np.zeros(6))
    k_t: float = 0.0
    k_alpha: FloatArray = field(default_factory=lambda: np.zeros(6))
    trajectory_progress: float = 0.0
    trajectory_name: str | None = None


class FlightSoftware:
    """Modes, checks, failsafes and the control loop of the simulated vehicle (the navigator's
    modes in ``AutoModes``)."""

    def __init__(self, model: VehicleModel, params: ParameterStore, control_dt_s: float,
                 builtin_trajectory: Callable[[int], Trajectory] | None = None, *,
                 allocator: FlightAllocator | None = None) -> None:
        self.model = model
        self.params = params
        self.dt_s = control_dt_s
        self.control = ControlLaw(model, params, control_dt_s, allocator)
        params.add_guard(self._param_guard)
        self._builtin = builtin_trajectory
        self.armed = False
        self.mode = FlightMode.IDLE
        self.status = FirmwareStatus()
        self._texts: list[tuple[int, str]] = []
        self._time_s = 0.0
        self._est: KinematicState | None = None
        self._est_finite = False
        self._on_ground = True
        self._crashed = False
        # mode state
        self._hold_sp: Setpoint | None = None
        self._leg: PoseLeg | None = None
        self._descent: Descent | None = None
        self._touchdown_s: float | None = None
        self._traj: Trajectory | None = None
        self._traj_t0_s = 0.0
        self._offboard_sp: Setpoint | None = None
        self._offboard_stamp_s = -math.inf  # when it arrived (COM_OF_LOSS_T)
        self._offboard_valid_s = -math.inf  # the time its values are for
        self._obl_hold_since_s: float | None = None
        self._bat_warned = False
        self._bat_crit = False
        self.auto = AutoModes(self)
        self.nav = self.auto.nav
        self._omega_idle = math.sqrt(IDLE_THRUST_FRACTION * model.omega_sq_full)

    def _param_guard(self, name: str, _value: float | int) -> str | None:
        if name == "VX_ALLOC" and self.armed:
            return "VX_ALLOC can only be changed while disarmed"
        return None

    # ------------------------------------------------------------------ status texts
    def say(self, severity: int, text: str) -> None:
        self._texts.append((severity, text))

    def pop_status_texts(self) -> list[tuple[int, str]]:
        texts, self._texts = self._texts, []
        return texts

    def _refuse(self, text: str) -> CommandResult:
        self.say(SEVERITY_CRITICAL, text)
        return CommandResult(False, text)

    # ------------------------------------------------------------------ commands
    @property
    def airborne(self) -> bool:
        return not self._on_ground

    def arm(self, battery_remaining: float) -> CommandResult:
        if self.armed:
            return ACCEPTED
        if self._crashed:
            return self._refuse("Arming denied: vehicle crashed, restart the simulator")
        if self.airborne:
            return self._refuse("Arming denied: vehicle is not landed")
        if battery_remaining < float(self.params.get("BAT_CRIT_THR")):
            return self._refuse(
                f"Arming denied: battery critically low ({100 * battery_remaining:.0f}%)"
            )
        est = self._est
        if est is None or not self._est_finite:
            return self._refuse("Arming denied: no valid state estimate")
        if rotation_angle_rad(est.R, quat_to_rot(yaw_only(est.quat_wxyz))) > math.radians(
            ARMING_MAX_TILT_DEG
        ):
            return self._refuse("Arming denied: vehicle is not level")
        if self.mode == FlightMode.OFFBOARD and not self._offboard_fresh():
            return self._refuse("Arming denied: offboard mode without a setpoint stream")
        self.armed = True
        self.control.reset_integrators()
        self.say(SEVERITY_INFO, "Armed")
        return ACCEPTED

    def disarm(self, force: bool = False) -> CommandResult:
        if not self.armed:
            return ACCEPTED
        if self.airborne and not force:
            return self._refuse("Disarming denied: vehicle is not landed")
        self._disarm("Disarmed")
        return ACCEPTED

    def _disarm(self, text: str, severity: int = SEVERITY_INFO) -> None:
        self.armed = False
        self.mode = FlightMode.IDLE
        self._traj = None
        self._leg = None
        self._descent = None
        self.auto.reset()
        self.say(severity, text)

    def takeoff(self, altitude_m: float | None = None) -> CommandResult:
        alt = float(self.params.get("MIS_TAKEOFF_ALT")) if altitude_m is None else altitude_m
        spec = self.params.spec("MIS_TAKEOFF_ALT")
        if not math.isfinite(alt) or not spec.min <= alt <= spec.max:
            return self._refuse(
                f"Takeoff denied: altitude {alt!r} m outside [{spec.min:g}, {spec.max:g}] m"
            )
        if not self.armed:
            return self._refuse("Takeoff denied: vehicle is not armed")
        if self._crashed:
            return self._refuse("Takeoff denied: vehicle crashed")
        est = self._require_est()
        self.auto.reset()
        target = est.position_m.copy()
        target[2] = alt
        speed = float(self.params.get("MPC_TKO_SPEED"))
        self._leg = PoseLeg(self._time_s, est.position_m, yaw_only(est.quat_wxyz), target,
                            yaw_only(est.quat_wxyz), speed, TRANSFER_RATE_RAD_S)
        self.mode = FlightMode.TAKEOFF
        self.say(SEVERITY_INFO, f"Takeoff to {alt:.2f} m")
        return ACCEPTED

    def land(self) -> CommandResult:
        if not self.armed:
            return self._refuse("Land denied: vehicle is not armed")
        self._start_descent()
        self.auto.reset()
        self.mode = FlightMode.LAND
        self.say(SEVERITY_INFO, "Landing")
        return ACCEPTED

    def _start_descent(self, over: Setpoint | None = None) -> None:
        """Level, then descend at MPC_LAND_SPEED until the land detector disarms; from where
        the vehicle is, or from ``over`` (a land item's spot)."""
        est = self._require_est()
        if over is None:
            start_p, start_q = self._reference_pose(est)
        else:
            start_p, start_q = over.position_m.copy(), over.quat_wxyz.copy()
        level = yaw_only(start_q)
        # Level first (an omnidirectional vehicle may be anywhere in attitude), then descend.
        self._leg = None
        if rotation_angle_rad(quat_to_rot(start_q), quat_to_rot(level)) > math.radians(2.0):
            self._leg = PoseLeg(self._time_s, start_p, start_q, start_p, level,
                                TRANSFER_SPEED_M_S, TRANSFER_RATE_RAD_S)
        t0 = self._time_s if self._leg is None else self._leg.end_s
        self._descent = Descent(t0, start_p, level, float(self.params.get("MPC_LAND_SPEED")),
                                LAND_FLOOR_M)
        self._touchdown_s = None

    def hold(self) -> CommandResult:
        if not self.armed or not self.airborne:
            self.mode = FlightMode.IDLE
            self._traj = None
            return ACCEPTED
        self._enter_hold()
        return ACCEPTED

    def _enter_hold(self) -> None:
        est = self._require_est()
        pos, quat = self._reference_pose(est)
        self._hold_sp = Setpoint.hold(pos.copy(), quat.copy())
        self.mode = FlightMode.HOLD
        self._traj = None
        self._leg = None
        self._descent = None
        self.auto.reset()

    def _reference_pose(self, est: KinematicState) -> tuple[FloatArray, FloatArray]:
        """Where a new mode starts from: the last setpoint's pose when the vehicle is at it (no
        jump), else the estimate (a far offboard target is not where PX4 would hold either)."""
        sp = self.status.setpoint
        if sp is not None and leash(sp, est.position_m, est.quat_wxyz, LEASH_POS_M,
                                    LEASH_ATT_RAD) is sp:
            return sp.position_m.copy(), sp.quat_wxyz.copy()
        return est.position_m.copy(), est.quat_wxyz.copy()

    def set_mode(self, mode: FlightMode) -> CommandResult:
        if mode == FlightMode.IDLE or mode == FlightMode.HOLD:
            self._obl_hold_since_s = None
            return self.hold()
        if mode == FlightMode.TAKEOFF:
            return self.takeoff()
        if mode == FlightMode.LAND:
            return self.land()
        if mode == FlightMode.OFFBOARD:
            if not self._offboard_fresh():
                return self._refuse("Offboard denied: no offboard setpoint stream")
            self.mode = FlightMode.OFFBOARD
            self._obl_hold_since_s = None
            self._traj = None
            self.auto.reset()
            self.say(SEVERITY_INFO, "Offboard")
            return ACCEPTED
        if mode == FlightMode.MISSION:
            return self.auto.start_mission()
        if mode == FlightMode.RTL:
            return self.auto.return_to_launch()
        if mode == FlightMode.PLAYBACK:
            if self._builtin is None:
                return self._refuse("Playback denied: no built-in trajectories")
            return self.start_playback(self._builtin(int(self.params.get("VX_TRAJ"))))
        return self._refuse(f"Mode {mode} not supported")

    def start_playback(self, trajectory: Trajectory) -> CommandResult:
        if not self.armed:
            return self._refuse("Playback denied: vehicle is not armed")
        if not self.airborne:
            return self._refuse("Playback denied: take off first")
        est = self._require_est()
        self.auto.reset()
        start = trajectory.sample(0.0)
        p0, q0 = self._reference_pose(est)
        self._leg = None
        d_pos = float(np.linalg.norm(start.position_m - p0))
        d_att = rotation_angle_rad(quat_to_rot(q0), start.R)
        if d_pos > TRANSFER_POS_TOL_M or d_att > TRANSFER_ATT_TOL_RAD:
            self._leg = PoseLeg(self._time_s, p0, q0, start.position_m, start.quat_wxyz,
                                TRANSFER_SPEED_M_S, TRANSFER_RATE_RAD_S)
        self._traj = trajectory
        self._traj_t0_s = self._time_s if self._leg is None else self._leg.end_s
        self.mode = FlightMode.PLAYBACK
        self.say(SEVERITY_INFO, f"Playback of {trajectory.name} ({trajectory.duration_s:.1f} s)")
        return ACCEPTED

    def set_offboard_setpoint(self, setpoint: Setpoint, time_s: float,
                              valid_at_s: float | None = None) -> bool:
        """Store a streamed setpoint that arrived at ``time_s`` and holds the values for
        ``valid_at_s`` (<= ``time_s``; default ``time_s``); False (and ignored) if it has
        non-finite values."""
        values = (setpoint.position_m, setpoint.velocity_m_s, setpoint.acceleration_m_s2,
                  setpoint.quat_wxyz, setpoint.angular_velocity_rad_s,
                  setpoint.angular_acceleration_rad_s2)
        if not np.isfinite(np.concatenate(values)).all():
            return False
        q = np.asarray(setpoint.quat_wxyz, dtype=np.float64)
        n = float(np.linalg.norm(q))
        if not n > 0.5:
            return False
        self._offboard_sp = Setpoint(
            position_m=np.array(setpoint.position_m, dtype=np.float64),
            velocity_m_s=np.array(setpoint.velocity_m_s, dtype=np.float64),
            acceleration_m_s2=np.array(setpoint.acceleration_m_s2, dtype=np.float64),
            quat_wxyz=q / n,
            angular_velocity_rad_s=np.array(setpoint.angular_velocity_rad_s, dtype=np.float64),
            angular_acceleration_rad_s2=np.array(setpoint.angular_acceleration_rad_s2,
                                                 dtype=np.float64),
        )
        self._offboard_stamp_s = time_s
        valid = time_s if valid_at_s is None or not math.isfinite(valid_at_s) else valid_at_s
        self._offboard_valid_s = min(valid, time_s)
        return True

    def _offboard_fresh(self) -> bool:
        timeout_s = float(self.params.get("COM_OF_LOSS_T"))
        return self._offboard_sp is not None and self._time_s - self._offboard_stamp_s <= timeout_s

    def _require_est(self) -> KinematicState:
        if self._est is None:
            raise RuntimeError("flight software has no state estimate yet (call update first)")
        return self._est

    # ------------------------------------------------------------------ the loop
    def update(self, time_s: float, est: KinematicState, alpha_meas_rad: FloatArray,
               crashed: bool, battery_remaining: float) -> ActuatorCommand:
        """One control period: failsafes, mode logic, setpoint, control and allocation."""
        self._time_s = time_s
        self._est = est
        ok = self._est_finite = self.control.load_estimate(est)
        v = est.velocity_m_s
        speed = math.sqrt(float(v[0]) ** 2 + float(v[1]) ** 2 + float(v[2]) ** 2)
        self._on_ground = ok and est.position_m[2] < LANDED_HEIGHT_M and speed < LANDED_SPEED_M_S
        if (crashed or not ok) and not self._crashed:
            self._crashed = True
            self._disarm("Crash detected: motors stopped", SEVERITY_CRITICAL)
        self._battery_failsafe(battery_remaining)
        if ok:
            self.auto.geofence(est)
        if not self.armed:
            return self._idle(alpha_meas_rad, armed=False)
        sp = self._mode_setpoint()
        if not self.armed:  # the mode logic disarmed (landed)
            return self._idle(alpha_meas_rad, armed=False)
        if sp is None:
            return self._idle(alpha_meas_rad, armed=True)
        st = self.status
        st.setpoint = sp
        sp = leash(sp, est.position_m, est.quat_wxyz, LEASH_POS_M, LEASH_ATT_RAD)
        out = self.control.step(sp, alpha_meas_rad, integrate=self.airborne,
                                preview=self._preview())
        st.desired_wrench_b = out.desired_wrench_b
        st.alpha_cmd_rad = out.command.alpha_rad
        st.k_t = out.k_t
        st.k_alpha = out.k_alpha
        return out.command

    def _preview(self) -> TrajectorySamples | None:
        """The trajectory at the allocator's preview times ahead in PLAYBACK after the transfer
        leg (flight.preview); else None."""
        offsets, traj, leg = self.control.preview_offsets_s, self._traj, self._leg
        if (offsets.size == 0 or self.mode != FlightMode.PLAYBACK or traj is None
                or (leg is not None and self._time_s < leg.end_s)):
            return None
        return traj.sample_many(self._time_s - self._traj_t0_s + offsets)

    def _idle(self, alpha_meas_rad: FloatArray, armed: bool) -> ActuatorCommand:
        self.control.reset_integrators()
        st = self.status
        st.setpoint = None
        st.desired_wrench_b = np.zeros(6)
        st.k_t = 0.0
        st.k_alpha = np.zeros(6)
        if not self._crashed:
            st.alpha_cmd_rad = np.array(alpha_meas_rad, dtype=np.float64)
        omega = np.full(12, self._omega_idle if armed else 0.0)
        return ActuatorCommand(st.alpha_cmd_rad.copy(), omega, armed=armed)

    def _battery_failsafe(self, remaining: float) -> None:
        # PX4's texts and severities (commander battery_failsafe, state_machine_helper.cpp:
        # mavlink_log_critical for the low warning, mavlink_log_emergency for the critical
        # level with the LAND action, this simulator's failsafe action).
        if self._bat_warned and self._bat_crit:
            return
        if remaining < float(self.params.get("BAT_LOW_THR")) and not self._bat_warned:
            self._bat_warned = True
            self.say(SEVERITY_CRITICAL, "Low battery level! Return advised")
        if remaining < float(self.params.get("BAT_CRIT_THR")) and not self._bat_crit:
            self._bat_crit = True
            self.say(SEVERITY_EMERGENCY, "Critical battery level!, landing")
            if self.armed and self.airborne and self.mode != FlightMode.LAND:
                self.land()

    def _mode_setpoint(self) -> Setpoint | None:
        t = self._time_s
        mode = self.mode
        st = self.status
        st.trajectory_name = self._traj.name if self._traj is not None else None
        if mode == FlightMode.IDLE:
            return None
        if mode == FlightMode.TAKEOFF:
            leg = self._leg
            assert leg is not None
            if t >= leg.end_s:
                self._hold_sp = Setpoint.hold(leg.p1.copy(), leg.q1.copy())
                self.mode = FlightMode.HOLD
                self._leg = None
                self.say(SEVERITY_INFO, "Takeoff complete, holding")
                return self._hold_sp
            return leg.sample(t)
        if mode == FlightMode.MISSION:
            return self.auto.nav_setpoint(self.nav.mission, t)
        if mode == FlightMode.RTL:
            return self.auto.nav_setpoint(self.nav.rtl, t)
        if mode == FlightMode.HOLD and self.nav.goto is not None:
            return self.auto.nav_setpoint(self.nav.goto, t)
        if mode == FlightMode.HOLD:
            if self._obl_hold_since_s is not None and (
                t - self._obl_hold_since_s >= float(self.params.get("VX_OBL_HOLD_T"))
            ):
                self._obl_hold_since_s = None
                self.say(SEVERITY_CRITICAL, "Failsafe: offboard lost, landing")
                self.land()
                return self._mode_setpoint()
            if not self.airborne and self._hold_sp is None:
                return None
            if self._hold_sp is None:
                self._enter_hold()
            return self._hold_sp
        if mode == FlightMode.LAND:
            return self._land_setpoint(t)
        if mode == FlightMode.OFFBOARD:
            if not self._offboard_fresh():
                self.say(SEVERITY_CRITICAL, "Failsafe: offboard setpoints lost, holding")
                if self.airborne:
                    self._enter_hold()
                    self._obl_hold_since_s = t
                    return self._hold_sp
                self._disarm("Offboard lost on the ground: disarmed")
                return None
            assert self._offboard_sp is not None
            ahead_s = min(t - self._offboard_valid_s, OFFBOARD_EXTRAPOLATION_MAX_S)
            return self._offboard_sp.advanced(ahead_s) if ahead_s > 0.0 else self._offboard_sp
        if mode == FlightMode.PLAYBACK:
            traj = self._traj
            assert traj is not None
            if self._leg is not None and t < self._leg.end_s:
                st.trajectory_progress = 0.0
                return self._leg.sample(t)
            tau = t - self._traj_t0_s
            st.trajectory_progress = min(1.0, max(0.0, tau / traj.duration_s))
            if tau > traj.duration_s:
                end = traj.sample(traj.duration_s)
                self.say(SEVERITY_INFO, f"Playback of {traj.name} complete, holding")
                self._hold_sp = Setpoint.hold(end.position_m.copy(), end.quat_wxyz.copy())
                self.mode = FlightMode.HOLD
                self._traj = None
                self._leg = None
                return self._hold_sp
            return traj.sample(tau)
        return None

    def _land_setpoint(self, t: float) -> Setpoint | None:
        est = self._require_est()
        if self._leg is not None and t < self._leg.end_s:
            return self._leg.sample(t)
        descent = self._descent
        assert descent is not None
        if est.position_m[2] < LANDED_HEIGHT_M:
            # Touchdown: rotors to idle, disarm after COM_DISARM_LAND on the ground (PX4: a
            # value of 0 or less disables the auto-disarm; the vehicle stays armed at idle).
            if self._touchdown_s is None:
                self._touchdown_s = t
                self.say(SEVERITY_INFO, "Landing detected")
            delay_s = float(self.params.get("COM_DISARM_LAND"))
            if delay_s > 0.0 and t - self._touchdown_s >= delay_s:
                self._disarm("Landed: disarmed")
            return None
        self._touchdown_s = None
        return descent.sample(t)

