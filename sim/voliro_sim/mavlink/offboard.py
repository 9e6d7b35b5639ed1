"""Combine SET_POSITION_TARGET_LOCAL_NED and SET_ATTITUDE_TARGET into one 6-DOF Setpoint.

The contract (docs/architecture.md): the setpoint is the latest position target (position,
velocity, acceleration, NED) plus the latest attitude target (quaternion, body rates, FRD).
Rules, as in docs/mavlink.md:
- fields whose type_mask bit says "ignore" are not used: an ignored position axis holds the
  current estimate on that axis, ignored velocity/acceleration are zero;
- the attitude is the latest SET_ATTITUDE_TARGET quaternion; without one, the level attitude
  of the position target's yaw; without that, the attitude being held (the current setpoint's);
- the angular velocity is the attitude target's body rates, else the position target's yaw
  rate about the vertical;
- the angular acceleration (feed-forward; MAVLink has no field for it) is the attitude
  target's body rates differenced over their arrival times (``RateDifferentiator``), else 0;
- a message with a NaN/inf in a used field, an unknown frame, FORCE_SET, or a value outside the
  endpoint's sanity bounds is refused whole (the previous setpoint stays) with a reason;
- each target is dated with the time it arrived (``time_s``); the combined setpoint is for the
  newer one's time, the older part carried forward to it by its own derivatives
  (``Setpoint.translation_advanced`` / ``rotation_advanced``), so a 50 Hz position stream
  combined with a 250 Hz attitude stream is not a staircase.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Any

import numpy as np
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_core.types import FloatArray, KinematicState, Setpoint

from voliro_sim.flight.firmware import OFFBOARD_EXTRAPOLATION_MAX_S

# Sanity bounds of the protocol layer (not vehicle limits: the flight software applies those).
MAX_POSITION_M = 1000.0
MAX_VELOCITY_M_S = 100.0
MAX_ACCELERATION_M_S2 = 100.0
MAX_RATE_RAD_S = 50.0
# A quaternion further than this from unit norm is refused, closer ones are normalised.
QUAT_NORM_TOLERANCE = 0.1

_PT = mavlink
_POS_IGNORE = (
    _PT.POSITION_TARGET_TYPEMASK_X_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_Y_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_Z_IGNORE,
)
_VEL_IGNORE = (
    _PT.POSITION_TARGET_TYPEMASK_VX_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_VY_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_VZ_IGNORE,
)
_ACC_IGNORE = (
    _PT.POSITION_TARGET_TYPEMASK_AX_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_AY_IGNORE,
    _PT.POSITION_TARGET_TYPEMASK_AZ_IGNORE,
)
_RATE_IGNORE = (
    _PT.ATTITUDE_TARGET_TYPEMASK_BODY_ROLL_RATE_IGNORE,
    _PT.ATTITUDE_TARGET_TYPEMASK_BODY_PITCH_RATE_IGNORE,
    _PT.ATTITUDE_TARGET_TYPEMASK_BODY_YAW_RATE_IGNORE,
)


# The slowest setpoint stream docs/mavlink.md allows (50 Hz): its period, and the number of
# such periods without a body-rate setpoint after which differencing restarts from zero (a
# stale setpoint's rate change is not an acceleration of the setpoint stream).
SLOWEST_SETPOINT_PERIOD_S = 1.0 / 50.0
FEEDFORWARD_GAP_PERIODS = 5.0  # as far as the flight software carries a setpoint forward


def max_angular_acceleration_rad_s2(model: VehicleModel) -> FloatArray:
    """Per body axis (FLU), an upper bound of what the vehicle can accelerate: every rotor at
    full thrust with the largest lever arm it has (arm length) plus its drag torque
    (c_d * thrust), over the principal inertia of that axis. No commanded feed-forward beyond
    it can be flown, so a larger differenced value is arrival jitter, not the trajectory."""
    n_rotors = len(model.spin)
    tau_bound_nm = n_rotors * model.rotor_full_thrust_n * (model.arm_length_m + abs(model.c_d))
    bound: FloatArray = tau_bound_nm / np.diag(model.inertia_kg_m2)
    return bound


class RateDifferentiator:
    """Angular-acceleration feed-forward from consecutive body-rate setpoints.

    The body-frame derivative of omega equals its world-frame one (omega x omega = 0), so
    the slope of the setpoint's body rates over their arrival times is the setpoint's body
    angular acceleration. Arrival times are jittered (here quantised to the endpoint's poll:
    two messages in one poll, none in the next), so a plain two-sample difference would
    alternate between half and twice the true value. The slope is therefore a least-squares
    fit over the samples of the last ``window_s`` (a low-pass whose lag is about half the
    window). Guards: a gap between arrivals over ``max_gap_s`` (a stale setpoint), a first
    sample or a reset restart at 0; each axis is clamped to ``max_abs_rad_s2``; a non-finite
    sample is ignored.
    """

    def __init__(self, max_abs_rad_s2: FloatArray, max_gap_s: float, window_s: float) -> None:
        bound = np.asarray(max_abs_rad_s2, dtype=np.float64).reshape(3)
        if not (np.all(np.isfinite(bound)) and np.all(bound > 0.0)):
            raise ValueError(f"max_abs_rad_s2 must be finite and > 0, got {bound}")
        if not 0.0 < window_s <= max_gap_s:
            raise ValueError(f"need 0 < window_s <= max_gap_s, got {window_s}, {max_gap_s}")
        self.max_abs_rad_s2 = bound
        self.max_gap_s = float(max_gap_s)
        self.window_s = float(window_s)
        self._t_s: deque[float] = deque()
        self._rates: deque[FloatArray] = deque()
        self.value_rad_s2: FloatArray = np.zeros(3)

    def reset(self) -> None:
        self._t_s.clear()
        self._rates.clear()
        self.value_rad_s2 = np.zeros(3)

    def update(self, time_s: float, rates_rad_s: FloatArray) -> FloatArray:
        """Take a body-rate setpoint that arrived at ``time_s``; returns the feed-forward."""
        rates = np.asarray(rates_rad_s, dtype=np.float64).reshape(3)
        if not (math.isfinite(time_s) and np.all(np.isfinite(rates))):
            return self.value_rad_s2.copy()
        if self._t_s and not 0.0 <= time_s - self._t_s[-1] <= self.max_gap_s:
            self.reset()  # stale (or a clock going back): no rate history to difference
        if self._t_s and time_s == self._t_s[-1]:
            self._rates[-1] = rates  # same stamp (ms resolution): the newer sample replaces it
        else:
            self._t_s.append(time_s)
            self._rates.append(rates)
        # The window, but never fewer than two samples: a sparse stream (a starved sender)
        # still gives its slope, from samples dated by their sender's clock.
        while len(self._t_s) > 2 and time_s - self._t_s[0] > self.window_s:
            self._t_s.popleft()
            self._rates.popleft()
        t = np.fromiter(self._t_s, dtype=np.float64)
        dt = t - t.mean()
        var = float(dt @ dt)
        if len(t) < 2 or var <= 0.0:  # one arrival time only: no slope yet
            self.value_rad_s2 = np.zeros(3)
        else:
            slope = dt @ np.asarray(self._rates) / var
            self.value_rad_s2 = np.clip(slope, -self.max_abs_rad_s2, self.max_abs_rad_s2)
        return self.value_rad_s2.copy()


class SenderClock:
    """Dates one sender's setpoints by its own clock (their ``time_boot_ms``) on ours.

    Arrival dating alone misdates a setpoint that waited in the sender between being sampled
    and being sent (a ground station thread preempted between its two SET_*_TARGET sends);
    its content is then older than its arrival by the wait, and at 1.5 rad/s a 30 ms wait is
    a 2.6 deg step of the reference. The sender stamps each setpoint when it samples it, so
    the offset between its clock and ours is the smallest (arrival - stamp) seen: the least
    delayed message (the link's latency). Over the last ``window_s`` that minimum follows a
    changing latency. A stamp of 0 (not given) or one going back (a restarted sender) falls
    back to the arrival. The result is never after the arrival nor more than ``max_lag_s``
    before it. Like PX4's timesync of remote timestamps, but from the stream itself."""

    def __init__(self, window_s: float = 1.0, max_lag_s: float = OFFBOARD_EXTRAPOLATION_MAX_S):
        self.window_s = float(window_s)
        self.max_lag_s = float(max_lag_s)
        self._delays: deque[tuple[float, float]] = deque()  # (arrival_s, delay_s), rising
        self._last_stamp_s: float | None = None

    def reset(self) -> None:
        self._delays.clear()
        self._last_stamp_s = None

    def valid_at(self, stamp_ms: int, arrival_s: float) -> float:
        """The time (our clock) at which a setpoint stamped ``stamp_ms`` by its sender and
        arriving at ``arrival_s`` holds its values."""
        if stamp_ms <= 0:
            self.reset()
            return arrival_s
        stamp_s = stamp_ms * 1e-3
        if self._last_stamp_s is not None and stamp_s < self._last_stamp_s:
            self.reset()
        self._last_stamp_s = stamp_s
        delay_s = arrival_s - stamp_s
        delays = self._delays  # a sliding-window minimum: delays rise from the left
        while delays and delays[-1][1] >= delay_s:
            delays.pop()
        delays.append((arrival_s, delay_s))
        while delays[0][0] < arrival_s - self.window_s:
            delays.popleft()
        valid_s = stamp_s + delays[0][1]
        return min(arrival_s, max(valid_s, arrival_s - self.max_lag_s))


class SetpointError(ValueError):
    """A setpoint message that is ignored; the message says why (sent as STATUSTEXT)."""


@dataclass
class _PositionTarget:
    position_ned: list[float | None]  # None = axis ignored
    velocity_ned: FloatArray
    acceleration_ned: FloatArray
    yaw_rad: float | None
    yaw_rate_rad_s: float | None


@dataclass
class _AttitudeTarget:
    quat_enu_flu: FloatArray | None
    rates_flu: FloatArray | None
    angular_acceleration_flu: FloatArray | None = None


def _finite(name: str, value: float, bound: float) -> float:
    v = float(value)
    if not math.isfinite(v):
        raise SetpointError(f"offboard setpoint ignored: {name} is not finite")
    if abs(v) > bound:
        raise SetpointError(f"offboard setpoint ignored: |{name}| = {abs(v):.3g} > {bound:g}")
    return v


class OffboardAssembler:
    """Keeps the latest position and attitude targets and builds the combined Setpoint."""

    def __init__(self, feedforward: RateDifferentiator | None = None) -> None:
        self._pos: _PositionTarget | None = None
        self._att: _AttitudeTarget | None = None
        # When each target arrived (None: not known, taken as current).
        self._pos_s: float | None = None
        self._att_s: float | None = None
        # None: no angular-acceleration feed-forward (0), as the message carries none.
        self.feedforward = feedforward

    def reset(self) -> None:
        self._pos = None
        self._att = None
        self._pos_s = None
        self._att_s = None
        if self.feedforward is not None:
            self.feedforward.reset()

    def position_target(
        self,
        msg: Any,
        estimate: KinematicState,
        held: Setpoint | None,
        time_s: float | None = None,
    ) -> Setpoint:
        """Accept a SET_POSITION_TARGET_LOCAL_NED arriving at simulated ``time_s``; raises
        SetpointError. The result is the setpoint for ``time_s``."""
        if msg.coordinate_frame != mavlink.MAV_FRAME_LOCAL_NED:
            raise SetpointError(
                f"offboard setpoint ignored: frame {msg.coordinate_frame}"
                " (only MAV_FRAME_LOCAL_NED)"
            )
        mask = int(msg.type_mask)
        if mask & mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET:
            raise SetpointError("offboard setpoint ignored: force setpoints are not supported")
        pos: list[float | None] = []
        for name, bit, value in zip("xyz", _POS_IGNORE, (msg.x, msg.y, msg.z), strict=True):
            pos.append(None if mask & bit else _finite(name, value, MAX_POSITION_M))
        vel = np.zeros(3)
        for i, (name, bit, value) in enumerate(
            zip(("vx", "vy", "vz"), _VEL_IGNORE, (msg.vx, msg.vy, msg.vz), strict=True)
        ):
            if not mask & bit:
                vel[i] = _finite(name, value, MAX_VELOCITY_M_S)
        acc = np.zeros(3)
        for i, (name, bit, value) in enumerate(
            zip(("afx", "afy", "afz"), _ACC_IGNORE, (msg.afx, msg.afy, msg.afz), strict=True)
        ):
            if not mask & bit:
                acc[i] = _finite(name, value, MAX_ACCELERATION_M_S2)
        yaw = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE:
            yaw = _finite("yaw", msg.yaw, 4.0 * math.pi)
        yaw_rate = None
        if not mask & mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE:
            yaw_rate = _finite("yaw_rate", msg.yaw_rate, MAX_RATE_RAD_S)
        self._pos = _PositionTarget(pos, vel, acc, yaw, yaw_rate)
        self._pos_s = time_s
        return self._build(estimate, held, time_s)

    def attitude_target(
        self,
        msg: Any,
        estimate: KinematicState,
        held: Setpoint | None,
        time_s: float | None = None,
    ) -> Setpoint:
        """Accept a SET_ATTITUDE_TARGET arriving at simulated ``time_s``; raises SetpointError.

        With a feed-forward differentiator and ``time_s``, the body rates also give the
        setpoint's angular acceleration; otherwise it is 0. The result is the setpoint for
        ``time_s``."""
        mask = int(msg.type_mask)
        quat = None
        if not mask & mavlink.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE:
            q = np.array([_finite(f"q[{i}]", v, 2.0) for i, v in enumerate(msg.q)])
            norm = float(np.linalg.norm(q))
            if abs(norm - 1.0) > QUAT_NORM_TOLERANCE:
                raise SetpointError(f"offboard setpoint ignored: |q| = {norm:.3g} is not 1")
            quat = frames.quat_ned_frd_to_enu_flu_array(q / norm)
        rates = None
        if any(not mask & bit for bit in _RATE_IGNORE):
            frd = np.zeros(3)
            values = (msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate)
            for i, (name, bit, value) in enumerate(
                zip(("roll_rate", "pitch_rate", "yaw_rate"), _RATE_IGNORE, values, strict=True)
            ):
                if not mask & bit:
                    frd[i] = _finite(name, value, MAX_RATE_RAD_S)
            rates = frames.frd_to_flu_array(frd)
        if quat is None and rates is None:
            raise SetpointError("offboard setpoint ignored: attitude target ignores everything")
        ang_acc = None
        if self.feedforward is not None:
            if rates is None or time_s is None:
                self.feedforward.reset()
            else:
                ang_acc = self.feedforward.update(time_s, rates)
        self._att = _AttitudeTarget(quat, rates, ang_acc)
        self._att_s = time_s
        return self._build(estimate, held, time_s)

    def _build(
        self, estimate: KinematicState, held: Setpoint | None, time_s: float | None
    ) -> Setpoint:
        sp = self._combine(estimate, held)
        if time_s is None:
            return sp
        # The other target arrived earlier: carry its part forward to now (bounded).
        if self._pos is not None and self._pos_s is not None and self._pos_s < time_s:
            sp = sp.translation_advanced(min(time_s - self._pos_s, OFFBOARD_EXTRAPOLATION_MAX_S))
        if self._att is not None and self._att_s is not None and self._att_s < time_s:
            sp = sp.rotation_advanced(min(time_s - self._att_s, OFFBOARD_EXTRAPOLATION_MAX_S))
        return sp

    def _combine(self, estimate: KinematicState, held: Setpoint | None) -> Setpoint:
        sp = Setpoint()
        est_ned = frames.enu_to_ned_array(estimate.position_m)
        held_quat = held.quat_wxyz if held is not None else estimate.quat_wxyz
        if self._pos is not None:
            ned = np.array(
                [est_ned[i] if v is None else v for i, v in enumerate(self._pos.position_ned)]
            )
            sp.position_m = frames.ned_to_enu_array(ned)
            sp.velocity_m_s = frames.ned_to_enu_array(self._pos.velocity_ned)
            sp.acceleration_m_s2 = frames.ned_to_enu_array(self._pos.acceleration_ned)
        else:
            sp.position_m = (
                np.array(held.position_m, dtype=np.float64)
                if held is not None
                else np.array(estimate.position_m, dtype=np.float64)
            )
        att = self._att
        if att is not None and att.quat_enu_flu is not None:
            sp.quat_wxyz = att.quat_enu_flu
        elif self._pos is not None and self._pos.yaw_rad is not None:
            sp.quat_wxyz = np.array(frames.quat_from_yaw_ned(self._pos.yaw_rad))
        else:
            sp.quat_wxyz = np.array(held_quat, dtype=np.float64)
        if att is not None and att.rates_flu is not None:
            sp.angular_velocity_rad_s = att.rates_flu
            if att.angular_acceleration_flu is not None:
                sp.angular_acceleration_rad_s2 = att.angular_acceleration_flu
        elif self._pos is not None and self._pos.yaw_rate_rad_s is not None:
            # NED yaw rate is about down; body FLU z is up (level attitude).
            sp.angular_velocity_rad_s = np.array([0.0, 0.0, -self._pos.yaw_rate_rad_s])
        return sp
