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
    w1, x1, y1, z1 = np.asarray(a, dtype=np.float64)
    w2, x2, y2, z2 = np.asarray(b, dtype=np.float64)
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

    The one Euler-angle formula of the project: telemetry, the live state and reports use it.
    """
    w, x, y, z = (float(c) for c in np.asarray(q_wxyz, dtype=np.float64))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw
