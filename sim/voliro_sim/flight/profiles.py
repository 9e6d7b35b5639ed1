"""Setpoint generators of the automatic modes: take-off climb, landing descent, transfer.

All rest-to-rest legs use the minimum-jerk profile s(u) = 10u^3 - 15u^4 + 6u^5 (Flash & Hogan
1985) with its velocity and acceleration as feed-forward; attitude moves along the geodesic.
"""

from __future__ import annotations

import math

import numpy as np
from voliro_core.so3 import (
    quat_angle_rad,
    quat_from_axis_angle,
    quat_mul,
    quat_to_rot,
    rotation_angle_rad,
)
from voliro_core.types import Setpoint

from voliro_sim.physics.layout import FloatArray

MIN_JERK_PEAK = 1.875  # peak of ds/du


def _min_jerk(u: float) -> tuple[float, float, float]:
    u = min(max(u, 0.0), 1.0)
    s = 10 * u**3 - 15 * u**4 + 6 * u**5
    ds = 30 * u**2 - 60 * u**3 + 30 * u**4
    dds = 60 * u - 180 * u**2 + 120 * u**3
    return s, ds, dds


def yaw_only(quat_wxyz: FloatArray) -> FloatArray:
    """The attitude with roll and pitch removed (heading kept): level on the gear."""
    w, x, y, z = quat_wxyz
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.array([math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)])


class PoseLeg:
    """Minimum-jerk move between two poses starting at t0_s, lasting duration_s."""

    def __init__(
        self,
        t0_s: float,
        p0_m: FloatArray,
        q0_wxyz: FloatArray,
        p1_m: FloatArray,
        q1_wxyz: FloatArray,
        max_speed_m_s: float,
        max_rate_rad_s: float,
        min_duration_s: float = 0.5,
    ) -> None:
        self.t0_s = t0_s
        self.p0 = np.array(p0_m, dtype=np.float64)
        self.p1 = np.array(p1_m, dtype=np.float64)
        self.q0 = np.array(q0_wxyz, dtype=np.float64)
        q1 = np.array(q1_wxyz, dtype=np.float64)
        if float(np.dot(self.q0, q1)) < 0.0:
            q1 = -q1  # shorter arc
        self.q1 = q1
        dist = float(np.linalg.norm(self.p1 - self.p0))
        R0, R1 = quat_to_rot(self.q0), quat_to_rot(q1)
        self.angle_rad = rotation_angle_rad(R0, R1)
        E = R0.T @ R1  # relative rotation in the start body frame
        axis = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        n = float(np.linalg.norm(axis))
        if n > 1e-9:
            self.axis_b = axis / n
        elif self.angle_rad > 1e-6:  # 180 deg: any axis perpendicular to the rotation plane
            w, v = np.linalg.eigh(E + E.T)
            self.axis_b = v[:, int(np.argmax(w))]
        else:
            self.axis_b = np.array([0.0, 0.0, 1.0])
        self.duration_s = max(
            min_duration_s,
            MIN_JERK_PEAK * dist / max_speed_m_s,
            MIN_JERK_PEAK * self.angle_rad / max_rate_rad_s,
        )

    @property
    def end_s(self) -> float:
        return self.t0_s + self.duration_s

    def sample(self, t_s: float) -> Setpoint:
        T = self.duration_s
        s, ds, dds = _min_jerk((t_s - self.t0_s) / T)
        d = self.p1 - self.p0
        q = quat_mul(self.q0, quat_from_axis_angle(self.axis_b, s * self.angle_rad))
        return Setpoint(
            position_m=self.p0 + s * d,
            velocity_m_s=ds / T * d,
            acceleration_m_s2=dds / (T * T) * d,
            quat_wxyz=q,
            angular_velocity_rad_s=ds / T * self.angle_rad * self.axis_b,
            angular_acceleration_rad_s2=dds / (T * T) * self.angle_rad * self.axis_b,
        )

    def sample_rows(self, times_s: list[float]) -> FloatArray:
        """``sample`` at each of times_s as rows (n, 19) of p, v, a, q, omega, omega_dot, with
        the same operations in the same order, vectorised over the times (flight.fastloop's
        blocks; tests compare both)."""
        T = self.duration_s
        prof = np.array([_min_jerk((t - self.t0_s) / T) for t in times_s]).reshape(-1, 3)
        s, ds, dds = prof[:, 0:1], prof[:, 1:2], prof[:, 2:3]
        d = self.p1 - self.p0
        ax = self.axis_b / np.linalg.norm(self.axis_b)  # quat_from_axis_angle's normalisation
        h = 0.5 * (s * self.angle_rad)
        w2, v2 = np.cos(h), np.sin(h) * ax
        x2, y2, z2 = v2[:, 0:1], v2[:, 1:2], v2[:, 2:3]
        w1, x1, y1, z1 = self.q0.tolist()
        out = np.empty((len(times_s), 19))
        out[:, 0:3] = self.p0 + s * d
        out[:, 3:6] = ds / T * d
        out[:, 6:9] = dds / (T * T) * d
        out[:, 9:13] = np.hstack([  # quat_mul(q0, q), as so3.quat_mul
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ])
        out[:, 13:16] = ds / T * self.angle_rad * self.axis_b
        out[:, 16:19] = dds / (T * T) * self.angle_rad * self.axis_b
        return out


class BrakeLeg:
    """A stop from a moving setpoint: per axis the quintic from (p0, v0, 0) to rest at
    p0 + v0 T / 2, x(u) = p0 + v0 T (u - u^3 + u^4 / 2), whose peak deceleration 1.5 |v0| / T
    is max_acc_m_s2 (a new mode's first leg starts at rest; this bridges to it without a jump
    in the velocity setpoint). The attitude is held."""

    def __init__(self, t0_s: float, p0_m: FloatArray, v0_m_s: FloatArray, q_wxyz: FloatArray,
                 max_acc_m_s2: float) -> None:
        self.t0_s = t0_s
        self.p0 = np.array(p0_m, dtype=np.float64)
        self.v0 = np.array(v0_m_s, dtype=np.float64)
        self.q1 = np.array(q_wxyz, dtype=np.float64)
        speed = float(np.linalg.norm(self.v0))
        self.duration_s = max(1e-3, 1.5 * speed / max_acc_m_s2)
        self.p1 = self.p0 + 0.5 * self.duration_s * self.v0

    @property
    def end_s(self) -> float:
        return self.t0_s + self.duration_s

    def sample(self, t_s: float) -> Setpoint:
        T = self.duration_s
        u = min(max((t_s - self.t0_s) / T, 0.0), 1.0)
        return Setpoint(
            position_m=self.p0 + self.v0 * T * (u - u**3 + 0.5 * u**4),
            velocity_m_s=self.v0 * (1.0 - 3.0 * u**2 + 2.0 * u**3),
            acceleration_m_s2=self.v0 * (-6.0 * u + 6.0 * u**2) / T,
            quat_wxyz=self.q1.copy(),
        )


class Descent:
    """Constant-speed descent from p0 (the landing setpoint), attitude level at the heading."""

    def __init__(self, t0_s: float, p0_m: FloatArray, quat_wxyz: FloatArray, speed_m_s: float,
                 floor_m: float) -> None:
        self.t0_s = t0_s
        self.p0 = np.array(p0_m, dtype=np.float64)
        self.q = yaw_only(np.asarray(quat_wxyz, dtype=np.float64))
        self.speed_m_s = speed_m_s
        self.floor_m = floor_m

    def sample(self, t_s: float) -> Setpoint:
        z = self.p0[2] - self.speed_m_s * max(0.0, t_s - self.t0_s)
        p = self.p0.copy()
        v = np.zeros(3)
        if z > self.floor_m:
            v[2] = -self.speed_m_s
        p[2] = max(z, self.floor_m)
        return Setpoint(position_m=p, velocity_m_s=v, quat_wxyz=self.q.copy())


def leash(sp: Setpoint, est_pos_m: FloatArray, est_quat_wxyz: FloatArray, max_pos_m: float,
          max_att_rad: float) -> Setpoint:
    """The setpoint pulled to within max_pos_m and max_att_rad of the estimate.

    A far setpoint (an offboard step, a hold after a disturbance) would otherwise ask for a
    wrench the rate-limited tilt arms cannot follow; PX4 likewise limits what its position
    controller demands. Within the leash the setpoint is returned unchanged (same object).
    """
    # Python floats for the check made every control period (numpy scalars are slower).
    sx, sy, sz = sp.position_m.tolist()
    ex, ey, ez = est_pos_m.tolist()
    dist = math.sqrt((sx - ex) ** 2 + (sy - ey) ** 2 + (sz - ez) ** 2)
    q_sp = sp.quat_wxyz
    angle = quat_angle_rad(q_sp, est_quat_wxyz)
    if dist <= max_pos_m and angle <= max_att_rad:
        return sp
    d = sp.position_m - est_pos_m
    pos = sp.position_m
    if dist > max_pos_m:
        pos = est_pos_m + d * (max_pos_m / dist)
    quat = q_sp
    if angle > max_att_rad:
        q0 = np.asarray(est_quat_wxyz, dtype=np.float64)
        q1 = q_sp if float(np.dot(q_sp, q0)) >= 0.0 else -q_sp
        R0 = quat_to_rot(q0)
        E = R0.T @ quat_to_rot(q1)
        axis = np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])
        n = float(np.linalg.norm(axis))
        if n > 1e-9:
            quat = quat_mul(q0, quat_from_axis_angle(axis / n, max_att_rad))
    return Setpoint(
        position_m=np.array(pos, dtype=np.float64),
        velocity_m_s=sp.velocity_m_s, acceleration_m_s2=sp.acceleration_m_s2,
        quat_wxyz=np.array(quat, dtype=np.float64),
        angular_velocity_rad_s=sp.angular_velocity_rad_s,
        angular_acceleration_rad_s2=sp.angular_acceleration_rad_s2,
    )
