"""Rotation helpers shared by the controller, physics and trajectories.

Quaternions are always ``wxyz`` (scalar first) and rotate body -> world: v_world = R(q) v_body.
Rotation matrices R are body -> world, as the paper's R. Small, allocation-free formulas in
plain numpy; the hot simulator loop has its own compiled copies (physics/).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


def hat(v: ArrayLike) -> FloatArray:
    """Skew-symmetric matrix with hat(a) b = a x b."""
    x, y, z = np.asarray(v, dtype=np.float64)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(S: ArrayLike) -> FloatArray:
    """Inverse of hat for a skew-symmetric matrix."""
    M = np.asarray(S, dtype=np.float64)
    return np.array([M[2, 1], M[0, 2], M[1, 0]])


def quat_normalize(q: ArrayLike) -> FloatArray:
    qa = np.asarray(q, dtype=np.float64)
    n = float(np.linalg.norm(qa))
    if not n > 0.0:
        raise ValueError("quaternion has zero norm")
    return qa / n


def quat_to_rot(q: ArrayLike) -> FloatArray:
    """R (body -> world) of a unit quaternion wxyz."""
    w, x, y, z = np.asarray(q, dtype=np.float64)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def rot_to_quat(R: ArrayLike) -> FloatArray:
    """Unit quaternion wxyz (w >= 0) of a rotation matrix (Shepperd's method)."""
    M = np.asarray(R, dtype=np.float64)
    tr = M[0, 0] + M[1, 1] + M[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = np.array(
            [0.25 * s, (M[2, 1] - M[1, 2]) / s, (M[0, 2] - M[2, 0]) / s, (M[1, 0] - M[0, 1]) / s]
        )
    elif M[0, 0] > M[1, 1] and M[0, 0] > M[2, 2]:
        s = 2.0 * np.sqrt(1.0 + M[0, 0] - M[1, 1] - M[2, 2])
        q = np.array(
            [(M[2, 1] - M[1, 2]) / s, 0.25 * s, (M[0, 1] + M[1, 0]) / s, (M[0, 2] + M[2, 0]) / s]
        )
    elif M[1, 1] > M[2, 2]:
        s = 2.0 * np.sqrt(1.0 + M[1, 1] - M[0, 0] - M[2, 2])
        q = np.array(
            [(M[0, 2] - M[2, 0]) / s, (M[0, 1] + M[1, 0]) / s, 0.25 * s, (M[1, 2] + M[2, 1]) / s]
        )
    else:
        s = 2.0 * np.sqrt(1.0 + M[2, 2] - M[0, 0] - M[1, 1])
        q = np.array(
            [(M[1, 0] - M[0, 1]) / s, (M[0, 2] + M[2, 0]) / s, (M[1, 2] + M[2, 1]) / s, 0.25 * s]
        )
    q = q / np.linalg.norm(q)
    out: FloatArray = q if q[0] >= 0.0 else -q
    return out


def quat_mul(a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Hamilton product a * b (wxyz): rotation b followed by a."""
    # Python floats: the same IEEE products and sums as numpy scalars, at half the cost
    w1, x1, y1, z1 = np.asarray(a, dtype=np.float64).tolist()
    w2, x2, y2, z2 = np.asarray(b, dtype=np.float64).tolist()
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conj(q: ArrayLike) -> FloatArray:
    qa = np.asarray(q, dtype=np.float64)
    return np.array([qa[0], -qa[1], -qa[2], -qa[3]])


def quat_from_axis_angle(axis: ArrayLike, angle_rad: float) -> FloatArray:
    ax = np.asarray(axis, dtype=np.float64)
    ax = ax / np.linalg.norm(ax)
    h = 0.5 * angle_rad
    return np.concatenate([[np.cos(h)], np.sin(h) * ax])


def quat_from_rotvec(rotvec: ArrayLike) -> FloatArray:
    """exp of a rotation vector (axis * angle, rad); identity for the zero vector."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.sqrt(r @ r))
    if angle < 1e-12:
        return np.array([1.0, 0.5 * r[0], 0.5 * r[1], 0.5 * r[2]])  # first order, unit to 1e-24
    h = 0.5 * angle
    return np.concatenate([[np.cos(h)], (np.sin(h) / angle) * r])


def rotation_angle_rad(R_a: ArrayLike, R_b: ArrayLike) -> float:
    """Geodesic angle between two rotations, in [0, pi]."""
    M = np.asarray(R_a, dtype=np.float64).T @ np.asarray(R_b, dtype=np.float64)
    c = 0.5 * (np.trace(M) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def quat_to_euler_zyx(q_wxyz: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad of a wxyz quaternion, Tait-Bryan z-y'-x'' (as MAVLink ATTITUDE).

    With its row-wise twin quat_to_euler_zyx_array, the one Euler-angle formula of the project:
    telemetry, the live state, trajectory previews and reports use it (degrees at their edge).
    """
    w, x, y, z = (float(c) for c in np.asarray(q_wxyz, dtype=np.float64))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_to_euler_zyx_array(q_wxyz: ArrayLike) -> FloatArray:
    """(N, 3) (roll, pitch, yaw) in rad of (N, 4) wxyz quaternions: quat_to_euler_zyx per row."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=1)


def quat_from_euler_zyx(roll_rad: float, pitch_rad: float, yaw_rad: float) -> FloatArray:
    """wxyz of R = Rz(yaw) Ry(pitch) Rx(roll) (Tait-Bryan z-y'-x''): quat_to_euler_zyx's inverse."""
    cr, sr = math.cos(0.5 * roll_rad), math.sin(0.5 * roll_rad)
    cp, sp = math.cos(0.5 * pitch_rad), math.sin(0.5 * pitch_rad)
    cy, sy = math.cos(0.5 * yaw_rad), math.sin(0.5 * yaw_rad)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


# Attitude error: the geodesic angle between two attitudes, q and -q alike. The chord form
# 4 asin(|a - b| / 2), with b the nearer of +-b, rather than 2 acos |a . b|: acos is flat at 1,
# so float32 quaternion rounding (MAVLink) in the dot product becomes hundredths of a degree
# at small angles, where the chord keeps full relative precision.


def quat_angle_rad(q_a: ArrayLike, q_b: ArrayLike) -> float:
    """Geodesic angle (rad, [0, pi]) between the attitudes of two wxyz quaternions (normalised
    here; q and -q are the same attitude); NaN if either is not finite or has zero norm, as
    quat_angle_rad_array. Plain floats: cheap enough for per-step use."""
    a0, a1, a2, a3 = np.asarray(q_a, dtype=np.float64).tolist()  # Python floats: fast math
    b0, b1, b2, b3 = np.asarray(q_b, dtype=np.float64).tolist()
    na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    nb = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
    if not (0.0 < na < math.inf and 0.0 < nb < math.inf):  # also False for NaN
        return math.nan
    a0, a1, a2, a3 = a0 / na, a1 / na, a2 / na, a3 / na
    b0, b1, b2, b3 = b0 / nb, b1 / nb, b2 / nb, b3 / nb
    minus = (a0 - b0) ** 2 + (a1 - b1) ** 2 + (a2 - b2) ** 2 + (a3 - b3) ** 2
    plus = (a0 + b0) ** 2 + (a1 + b1) ** 2 + (a2 + b2) ** 2 + (a3 + b3) ** 2
    return 4.0 * math.asin(min(1.0, 0.5 * math.sqrt(min(minus, plus))))


def quat_angle_rad_array(q_a: ArrayLike, q_b: ArrayLike) -> FloatArray:
    """quat_angle_rad per row of (N, 4) wxyz quaternions, (N,); NaN where a row is missing
    (not finite) or has zero norm."""
    qa = np.asarray(q_a, dtype=np.float64)
    qb = np.asarray(q_b, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        a = qa / np.linalg.norm(qa, axis=-1, keepdims=True)
        b = qb / np.linalg.norm(qb, axis=-1, keepdims=True)
    chord = np.minimum(np.linalg.norm(a - b, axis=-1), np.linalg.norm(a + b, axis=-1))
    # A missing or zero row is NaN through the division already (clip keeps NaN).
    angle: FloatArray = 4.0 * np.arcsin(np.clip(0.5 * chord, 0.0, 1.0))
    return angle
