"""Timed full-pose keyframes and their smooth interpolation with feed-forward derivatives.

Interpolation (C2: position, velocity and acceleration are continuous, and so are attitude,
angular velocity and angular acceleration):

* Every segment between two keyframes is a quintic Hermite polynomial in time that matches the
  value, first and second derivative at both keyframes. Continuity at the keyframes therefore
  holds by construction; what is left is choosing the derivatives at the keyframes.
* Knot velocities: the C2 cubic spline through the keyframes (one tridiagonal solve), clamped
  at every anchor: the first and last keyframe (their given velocity, else zero: start and
  end at rest), every keyframe with a given velocity, and both ends of a hold (the same
  position twice: zero velocity, so a repeated keyframe holds still instead of ringing).
* Knot accelerations: the spline's (the mean of the two one-sided cubic accelerations, equal
  at free knots), and zero at rest: first and last keyframe, holds, given zero velocities. A
  segment between free knots is therefore exactly the cubic spline; a rest-to-rest segment is
  the minimum-jerk profile of Flash & Hogan 1985 (peak speed 1.875 x distance / duration).
  Like any spline, sparse unevenly timed waypoints can swing past them: validation samples
  the interpolated path, and giving velocities (zero for stops) pins it down.
* Orientation uses the same scheme in the tangent space: on segment k, R(t) = R_k Exp(phi(t))
  with phi a quintic from 0 to theta_k = Log(R_k^T R_{k+1}), taken along the shorter arc (q and
  -q are the same attitude). Knot angular velocities (body frame) come from the keyframe or the
  same anchored spline on the mean segment rates theta_k / h_k (exact for turns about a fixed
  axis, an estimate otherwise), and the chart's boundary derivatives are mapped through the
  right Jacobian of SO(3), so omega and omega_dot are continuous across keyframes whatever
  the estimate (`so3_chart`).

Outside [0, duration_s] the setpoint holds the first / last pose at rest.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import solve_banded

from voliro_core.so3 import quat_angle_rad_array
from voliro_core.trajectory import so3_chart as ch
from voliro_core.trajectory.fast import sample_into, sample_many_into
from voliro_core.trajectory.issues import IssueCollector
from voliro_core.types import Setpoint

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

# |‖q‖ - 1| above this is an error (a typo, or not a quaternion); below it q is normalised.
QUAT_NORM_TOLERANCE = 0.01
# The shorter arc between keyframes this close to 180 deg apart is ill-defined.
MAX_KEYFRAME_ROTATION_DEG = 179.0
# Consecutive keyframes this close are a hold (rounding in a file must not make them a move).
HOLD_TOLERANCE_M = 1e-6
HOLD_TOLERANCE_RAD = 1e-6


@dataclass(frozen=True)
class Keyframe:
    """One timed full pose. Frames as ``voliro_core.types.Setpoint``: position and velocity in
    the world frame (ENU, z up, origin at the take-off point), quaternion wxyz body -> world,
    angular velocity in the body frame; None = not given (estimated by the interpolation)."""

    t_s: float
    position_m: FloatArray
    quat_wxyz: FloatArray
    velocity_m_s: FloatArray | None = None
    angular_velocity_rad_s: FloatArray | None = None


@dataclass(frozen=True)
class TrajectorySamples:
    """Vectorised samples: t_s (N,), position_m (N,3), velocity_m_s, acceleration_m_s2 (world),
    quat_wxyz (N,4) body -> world, angular_velocity_rad_s, angular_acceleration_rad_s2 (body)."""

    t_s: FloatArray
    position_m: FloatArray
    velocity_m_s: FloatArray
    acceleration_m_s2: FloatArray
    quat_wxyz: FloatArray
    angular_velocity_rad_s: FloatArray
    angular_acceleration_rad_s2: FloatArray

    # Short aliases (the names of docs/architecture.md's first draft).
    @property
    def position(self) -> FloatArray:
        return self.position_m

    @property
    def velocity(self) -> FloatArray:
        return self.velocity_m_s

    @property
    def acceleration(self) -> FloatArray:
        return self.acceleration_m_s2

    @property
    def angular_velocity(self) -> FloatArray:
        return self.angular_velocity_rad_s

    @property
    def angular_acceleration(self) -> FloatArray:
        return self.angular_acceleration_rad_s2

    def __len__(self) -> int:
        return int(self.t_s.shape[0])

    def setpoint(self, i: int) -> Setpoint:
        return Setpoint(
            position_m=self.position_m[i].copy(),
            velocity_m_s=self.velocity_m_s[i].copy(),
            acceleration_m_s2=self.acceleration_m_s2[i].copy(),
            quat_wxyz=self.quat_wxyz[i].copy(),
            angular_velocity_rad_s=self.angular_velocity_rad_s[i].copy(),
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2[i].copy(),
        )


def _spline_slopes(
    secants: FloatArray, h: FloatArray, anchored: BoolArray, v_anchor: FloatArray
) -> FloatArray:
    """Knot velocities (K, 3) of the C2 cubic spline through the knots, clamped at every
    anchored knot to v_anchor (so each stretch between anchors is a clamped cubic spline).

    Free interior knot k: h_k v_{k-1} + 2 (h_{k-1} + h_k) v_k + h_{k-1} v_{k+1}
    = 3 (h_k s_{k-1} + h_{k-1} s_k), s = secant slopes (equal second derivatives on both sides);
    one tridiagonal solve for all knots.
    """
    K = anchored.shape[0]
    free = ~anchored
    ab = np.zeros((3, K))  # banded storage: upper, main, lower diagonals
    rhs = np.where(anchored[:, None], v_anchor, 0.0)
    ab[1] = 1.0
    k = np.flatnonzero(free[1:-1]) + 1  # the first and last knots are always anchored
    hl, hr = h[k - 1], h[k]
    ab[1, k] = 2.0 * (hl + hr)
    ab[0, k + 1] = hl  # coefficient of v_{k+1} in row k
    ab[2, k - 1] = hr  # coefficient of v_{k-1} in row k
    rhs[k] = 3.0 * (hr[:, None] * secants[k - 1] + hl[:, None] * secants[k])
    out: FloatArray = solve_banded((1, 1), ab, rhs)
    return out


def _hermite3_acc(
    p0: FloatArray, p1: FloatArray, v0: FloatArray, v1: FloatArray, h: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Second derivative at the start and end of the cubic Hermite segment (per component)."""
    hh = h[:, None]
    d = (p1 - p0) / hh
    a0 = (6.0 * d - 4.0 * v0 - 2.0 * v1) / hh
    a1 = (-6.0 * d + 2.0 * v0 + 4.0 * v1) / hh
    return a0, a1


def _knot_accelerations(a_start: FloatArray, a_end: FloatArray, rest: BoolArray) -> FloatArray:
    """Knot accelerations from segment k's start acceleration a_start[k] and end acceleration
    a_end[k] (both (K-1, 3)): their mean (equal at free knots of a spline), zero at rest."""
    K = rest.shape[0]
    acc = np.zeros((K, 3))
    acc[1:-1] = 0.5 * (a_end[:-1] + a_start[1:])
    acc[rest] = 0.0
    return acc


def _anchors(given: FloatArray, hold: BoolArray) -> tuple[BoolArray, FloatArray, BoolArray]:
    """Anchored knots, their velocities, and the knots at rest.

    Anchored: the first and last keyframe (velocity given, else zero), every keyframe with a
    given velocity, and both ends of a hold segment (the same pose twice: zero velocity).
    At rest (zero acceleration too): first, last, hold ends, and given velocities of zero.
    """
    K = given.shape[0]
    is_given: BoolArray = np.isnan(given).sum(axis=1) == 0
    hold_knot = np.zeros(K, dtype=bool)
    hold_knot[:-1] |= hold
    hold_knot[1:] |= hold
    anchored = is_given | hold_knot
    anchored[[0, -1]] = True
    v = np.where(is_given[:, None], given, 0.0)
    v[hold_knot & ~is_given] = 0.0
    rest = hold_knot | (is_given & (v == 0.0).all(axis=1))
    rest[[0, -1]] = True
    return anchored, v, rest


def _quintic_coefficients(
    p0: FloatArray,
    v0: FloatArray,
    a0: FloatArray,
    p1: FloatArray,
    v1: FloatArray,
    a1: FloatArray,
    h: FloatArray,
) -> FloatArray:
    """Coefficients c_0..c_5 (M, 6, 3) with p(tau) = sum c_i tau^i, tau in [0, h] seconds."""
    hh = h[:, None]
    d = p1 - p0 - v0 * hh - 0.5 * a0 * hh**2
    e = v1 - v0 - a0 * hh
    f = a1 - a0
    c = np.empty((p0.shape[0], 6, 3))
    c[:, 0] = p0
    c[:, 1] = v0
    c[:, 2] = 0.5 * a0
    c[:, 3] = (10.0 * d - 4.0 * e * hh + 0.5 * f * hh**2) / hh**3
    c[:, 4] = (-15.0 * d + 7.0 * e * hh - f * hh**2) / hh**4
    c[:, 5] = (6.0 * d - 3.0 * e * hh + 0.5 * f * hh**2) / hh**5
    return c


def _poly_eval(c: FloatArray, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Value, first and second derivative of per-sample quintics c (N, 6, 3) at tau (N,)."""
    t = tau[:, None]
    p = c[:, 5]
    for i in range(4, -1, -1):
        p = p * t + c[:, i]
    v = 5.0 * c[:, 5]
    for i in range(4, 0, -1):
        v = v * t + i * c[:, i]
    a = 20.0 * c[:, 5]
    for i in range(4, 1, -1):
        a = a * t + i * (i - 1) * c[:, i]
    return p, v, a


class KeyframeSequence(Sequence[Keyframe]):
    """Read-only view of a trajectory's keyframes; builds each `Keyframe` only when read."""

    def __init__(self, traj: Trajectory) -> None:
        self._traj = traj

    def __len__(self) -> int:
        return self._traj.n_keyframes

    @overload
    def __getitem__(self, i: int) -> Keyframe: ...
    @overload
    def __getitem__(self, i: slice) -> tuple[Keyframe, ...]: ...
    def __getitem__(self, i: int | slice) -> Keyframe | tuple[Keyframe, ...]:
        if isinstance(i, slice):
            return tuple(self[k] for k in range(*i.indices(len(self))))
        n = len(self)
        if not -n <= i < n:
            raise IndexError(f"keyframe index {i} out of range for {n} keyframes")
        tr = self._traj
        v = tr.velocity_m_s[i]
        w = tr.angular_velocity_rad_s[i]
        return Keyframe(
            float(tr.t_s[i]),
            tr.position_m[i].copy(),
            tr.quat_wxyz[i].copy(),
            None if np.isnan(v).any() else v.copy(),
            None if np.isnan(w).any() else w.copy(),
        )


class Trajectory:
    """Timed 6-DOF keyframes with C2 interpolation (module docstring) and feed-forward.

    Build from arrays; rows of NaN in ``velocity_m_s`` / ``angular_velocity_rad_s`` mean "not
    given". Times are shifted so the first keyframe is at t = 0. Raises `TrajectoryError`
    listing every structural problem (shape, finiteness, time order, quaternion norm, fewer
    than two keyframes, consecutive attitudes 180 deg apart).
    """

    def __init__(
        self,
        t_s: ArrayLike,
        position_m: ArrayLike,
        quat_wxyz: ArrayLike,
        velocity_m_s: ArrayLike | None = None,
        angular_velocity_rad_s: ArrayLike | None = None,
        name: str = "trajectory",
    ) -> None:
        self.name = name
        t, p, q, v, w = _check_arrays(
            t_s, position_m, quat_wxyz, velocity_m_s, angular_velocity_rad_s
        )
        self.t_s: FloatArray = t - t[0]
        self.position_m: FloatArray = p
        self.quat_wxyz: FloatArray = q
        self.velocity_m_s: FloatArray = v  # NaN rows: not given
        self.angular_velocity_rad_s: FloatArray = w  # NaN rows: not given
        self.duration_s = float(self.t_s[-1])
        self._precompute()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_keyframes(
        cls, keyframes: list[Keyframe] | tuple[Keyframe, ...], name: str = "trajectory"
    ) -> Trajectory:
        nan3 = np.full(3, np.nan)
        return cls(
            [k.t_s for k in keyframes],
            [k.position_m for k in keyframes],
            [k.quat_wxyz for k in keyframes],
            [nan3 if k.velocity_m_s is None else k.velocity_m_s for k in keyframes],
            [
                nan3 if k.angular_velocity_rad_s is None else k.angular_velocity_rad_s
                for k in keyframes
            ],
            name=name,
        )

    @property
    def n_keyframes(self) -> int:
        return int(self.t_s.shape[0])

    @property
    def keyframes(self) -> KeyframeSequence:
        """The keyframes as given (quaternions normalised, times shifted to start at 0)."""
        return KeyframeSequence(self)

    def _precompute(self) -> None:
        t, p, q = self.t_s, self.position_m, self.quat_wxyz
        h = np.diff(t)
        # --- position
        sec = np.diff(p, axis=0) / h[:, None]
        anchored, v_anchor, rest = _anchors(
            self.velocity_m_s, np.linalg.norm(np.diff(p, axis=0), axis=1) <= HOLD_TOLERANCE_M
        )
        v = _spline_slopes(sec, h, anchored, v_anchor)
        a_s, a_e = _hermite3_acc(p[:-1], p[1:], v[:-1], v[1:], h)
        a = _knot_accelerations(a_s, a_e, rest)
        self._pos_coef = _quintic_coefficients(p[:-1], v[:-1], a[:-1], p[1:], v[1:], a[1:], h)
        # --- orientation: a sign-continuous chain so q_k . q_{k+1} >= 0 (shorter arc)
        flip = np.where(np.einsum("ij,ij->i", q[:-1], q[1:]) < 0.0, -1.0, 1.0)
        qc = q * np.concatenate([[1.0], np.cumprod(flip)])[:, None]
        self._q_chain: FloatArray = np.ascontiguousarray(qc)
        theta = ch.log_quat(ch.quat_mul(ch.quat_conj(qc[:-1]), qc[1:]))  # (K-1, 3)
        # Knot rates from the same spline on the rotation increments: theta_k / h_k is the
        # mean body rate over segment k (its axis is the same in frames k and k+1). Exact for
        # turns about a fixed axis, an estimate otherwise; continuity holds either way.
        anchored, w_anchor, w_rest = _anchors(
            self.angular_velocity_rad_s, np.linalg.norm(theta, axis=1) <= HOLD_TOLERANCE_RAD
        )
        w = _spline_slopes(theta / h[:, None], h, anchored, w_anchor)
        # chart of segment k (centred at q_k): phi from 0 to theta_k
        dphi0 = w[:-1]
        dphi1 = ch.jr_inv_apply(theta, w[1:])
        zeros = np.zeros_like(theta)
        a_s, _ = _hermite3_acc(zeros, theta, dphi0, dphi1, h)
        # end accelerations of segment k-1 seen in the chart of knot k: phi from -theta to 0
        dphi_prev = ch.jr_inv_apply(-theta, w[:-1])
        _, a_e = _hermite3_acc(-theta, zeros, dphi_prev, w[1:], h)
        wd = _knot_accelerations(a_s, a_e, w_rest)  # at phi = 0, omega_dot = phi_ddot
        _, coupling = ch.chart_rates(theta, dphi1, zeros)  # J_r_dot phi_dot at the segment end
        ddphi1 = ch.jr_inv_apply(theta, wd[1:] - coupling)
        self._phi_coef = _quintic_coefficients(zeros, dphi0, wd[:-1], theta, dphi1, ddphi1, h)
        self._knot_velocity = v
        self._knot_angular_velocity = w

    # ------------------------------------------------------------------ sampling
    def sample_many(self, t_s: ArrayLike) -> TrajectorySamples:
        """Samples at times t_s (N,) seconds; outside [0, duration] hold at rest (compiled)."""
        times = np.ascontiguousarray(np.atleast_1d(np.asarray(t_s, dtype=np.float64)))
        if times.ndim != 1:
            raise ValueError(f"t_s must be a 1-D array of times, got shape {times.shape}")
        if not np.isfinite(times).all():
            raise ValueError("sample times must be finite")
        out = np.empty((times.shape[0], 19))
        sample_many_into(times, self.t_s, self._pos_coef, self._phi_coef, self._q_chain, out)
        return TrajectorySamples(
            times,
            out[:, 0:3],
            out[:, 3:6],
            out[:, 6:9],
            out[:, 9:13],
            out[:, 13:16],
            out[:, 16:19],
        )

    def sample_many_numpy(self, t_s: ArrayLike) -> TrajectorySamples:
        """The same samples as `sample_many` computed with vectorised numpy from the formulas of
        this module and `so3_chart`: the reference the compiled kernel is tested against."""
        times = np.atleast_1d(np.asarray(t_s, dtype=np.float64))
        T = self.duration_s
        tc = np.clip(times, 0.0, T)
        seg = np.clip(np.searchsorted(self.t_s, tc, side="right") - 1, 0, self.n_keyframes - 2)
        tau = tc - self.t_s[seg]
        pos, vel, acc = _poly_eval(self._pos_coef[seg], tau)
        phi, dphi, ddphi = _poly_eval(self._phi_coef[seg], tau)
        quat = ch.quat_mul(self._q_chain[seg], ch.exp_quat(phi))
        quat /= np.linalg.norm(quat, axis=1, keepdims=True)
        w, wd = ch.chart_rates(phi, dphi, ddphi)
        outside = ((times < 0.0) | (times > T))[:, None]
        if outside.any():
            vel, acc, w, wd = (np.where(outside, 0.0, x) for x in (vel, acc, w, wd))
        return TrajectorySamples(times, pos, vel, acc, quat, w, wd)

    def sample(self, t_s: float) -> Setpoint:
        """The setpoint at time t_s (seconds from the start); holds at rest outside.

        Compiled (``fast.sample_into``, about a microsecond); the arrays of the returned
        Setpoint are views of one fresh buffer, so they are the caller's to keep or modify.
        """
        t = float(t_s)
        if not math.isfinite(t):
            raise ValueError(f"sample time must be finite, got {t_s!r}")
        out = np.empty(19)
        sample_into(t, self.t_s, self._pos_coef, self._phi_coef, self._q_chain, out)
        return Setpoint(
            position_m=out[0:3],
            velocity_m_s=out[3:6],
            acceleration_m_s2=out[6:9],
            quat_wxyz=out[9:13],
            angular_velocity_rad_s=out[13:16],
            angular_acceleration_rad_s2=out[16:19],
        )

    def times(self, rate_hz: float) -> FloatArray:
        """Uniform sample times over [0, duration] at rate_hz, including both ends."""
        n = max(2, math.ceil(self.duration_s * rate_hz) + 1)
        out: FloatArray = np.linspace(0.0, self.duration_s, n)
        return out

    def __repr__(self) -> str:
        return f"Trajectory({self.name!r}, {self.n_keyframes} keyframes, {self.duration_s:.3f} s)"


def _as_rows(
    x: ArrayLike | None, K: int, width: int, field: str, col: IssueCollector
) -> FloatArray:
    if x is None:
        return np.full((K, width), np.nan)
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 2 or a.shape != (K, width):
        col.add(None, field, f"expected shape ({K}, {width}), got {a.shape}")
        return np.full((K, width), np.nan)
    return a


def _check_arrays(
    t_s: ArrayLike,
    position_m: ArrayLike,
    quat_wxyz: ArrayLike,
    velocity_m_s: ArrayLike | None,
    angular_velocity_rad_s: ArrayLike | None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray]:
    """Shapes, finiteness, strictly increasing time, unit quaternions; every problem at once."""
    col = IssueCollector()
    t = np.asarray(t_s, dtype=np.float64)
    if t.ndim != 1:
        col.add(None, "t", f"expected a 1-D array of times, got shape {t.shape}")
        col.raise_if_any()
    K = int(t.shape[0])
    if K < 2:
        col.add(None, "keyframes", f"a trajectory needs at least 2 keyframes, got {K}")
        col.raise_if_any()
    p = _as_rows(position_m, K, 3, "position", col)
    q = _as_rows(quat_wxyz, K, 4, "quat_wxyz", col)
    v = _as_rows(velocity_m_s, K, 3, "velocity", col)
    w = _as_rows(angular_velocity_rad_s, K, 3, "angular_velocity", col)
    col.raise_if_any()
    for i in np.flatnonzero(~np.isfinite(t)):
        col.add(int(i), "t", f"time is not a finite number ({t[i]})", "finite")
    for arr, field in ((p, "position"), (q, "quat_wxyz")):
        for i in np.flatnonzero(~np.isfinite(arr).all(axis=1)):
            col.add(int(i), field, f"not finite: {arr[i].tolist()}", "finite")
    for arr, field in ((v, "velocity"), (w, "angular_velocity")):
        # a row is either all NaN (not given) or all finite
        given = ~np.isnan(arr).all(axis=1)
        for i in np.flatnonzero(given & ~np.isfinite(arr).all(axis=1)):
            col.add(int(i), field, f"not finite: {arr[i].tolist()}", "finite")
    dt = np.diff(t)
    for i in np.flatnonzero(~(dt > 0.0) & np.isfinite(dt)):
        col.add(
            int(i) + 1,
            "t",
            f"time {t[i + 1]} s is not after the previous keyframe's {t[i]} s",
            "strictly increasing time",
        )
    norm = np.linalg.norm(q, axis=1)
    for i in np.flatnonzero(np.isfinite(norm) & ~(np.abs(norm - 1.0) <= QUAT_NORM_TOLERANCE)):
        col.add(
            int(i),
            "quat_wxyz",
            f"quaternion norm {norm[i]:.6g} is not 1",
            f"|norm - 1| <= {QUAT_NORM_TOLERANCE}",
        )
    col.raise_if_any()
    q = q / norm[:, None]
    ang_deg = np.degrees(quat_angle_rad_array(q[:-1], q[1:]))
    for i in np.flatnonzero(ang_deg > MAX_KEYFRAME_ROTATION_DEG):
        col.add(
            int(i) + 1,
            "quat_wxyz",
            f"attitude is {ang_deg[i]:.1f} deg from the previous keyframe's: the shorter arc "
            "is ambiguous; add a keyframe in between",
            f"<= {MAX_KEYFRAME_ROTATION_DEG} deg between keyframes",
        )
    col.raise_if_any()
    return t, p, q, v, w
