"""The simulator's only conversion between its frames and MAVLink's (docs/conventions.md).

Inside the simulator: world ENU (x east, y north, z up), body FLU, quaternions wxyz body ->
world. On MAVLink (and in the ULog onboard logs, as PX4 logs them): local NED and body FRD.

    ENU -> NED: (x, y, z) -> (y, x, -z)          (the same map is its own inverse)
    FLU -> FRD: (x, y, z) -> (x, -y, -z)         (likewise)
    q_ned_frd = q(ENU->NED) * q_enu_flu * q(FLU->FRD)

Also the flat-earth projection of the local frame onto latitude/longitude around a fixed home,
PX4's azimuthal-equidistant map projection (``map_projection_reproject``) with its earth radius.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from voliro_core.so3 import quat_mul

FloatArray = NDArray[np.float64]

# Rotation taking ENU vectors to NED vectors as a quaternion (wxyz): 180 deg about (1, 1, 0)/sqrt 2.
_Q_ENU_TO_NED: FloatArray = np.array([0.0, math.sqrt(0.5), math.sqrt(0.5), 0.0])
# Rotation taking FRD body vectors to FLU body vectors: 180 deg about x.
_Q_FLU_TO_FRD: FloatArray = np.array([0.0, 1.0, 0.0, 0.0])

_WRENCH_FLU_TO_FRD: FloatArray = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])

# PX4 CONSTANTS_RADIUS_OF_EARTH (geo.h), used by its local <-> global map projection.
EARTH_RADIUS_M = 6371000.0


def enu_to_ned(v: ArrayLike) -> FloatArray:
    """A world vector (position, velocity, acceleration, force) ENU -> NED."""
    a = np.asarray(v, dtype=np.float64)
    return np.array([a[1], a[0], -a[2]])


def ned_to_enu(v: ArrayLike) -> FloatArray:
    """A world vector NED -> ENU (the map is an involution)."""
    return enu_to_ned(v)


def flu_to_frd(v: ArrayLike) -> FloatArray:
    """A body vector (angular velocity, force, torque) FLU -> FRD."""
    a = np.asarray(v, dtype=np.float64)
    return np.array([a[0], -a[1], -a[2]])


def frd_to_flu(v: ArrayLike) -> FloatArray:
    """A body vector FRD -> FLU (the map is an involution)."""
    return flu_to_frd(v)


def wrench_flu_to_frd(w: ArrayLike) -> FloatArray:
    """A body wrench [Fx, Fy, Fz, Mx, My, Mz] FLU -> FRD (force and torque both flip y, z)."""
    return np.asarray(w, dtype=np.float64) * _WRENCH_FLU_TO_FRD


def quat_enu_flu_to_ned_frd(q_wxyz: ArrayLike) -> FloatArray:
    """Attitude body(FLU) -> world(ENU) as body(FRD) -> world(NED), wxyz, w >= 0."""
    q = quat_mul(quat_mul(_Q_ENU_TO_NED, np.asarray(q_wxyz, dtype=np.float64)), _Q_FLU_TO_FRD)
    return q if q[0] >= 0.0 else -q


def quat_ned_frd_to_enu_flu(q_wxyz: ArrayLike) -> FloatArray:
    """Attitude body(FRD) -> world(NED) as body(FLU) -> world(ENU), wxyz, w >= 0."""
    # Both fixed rotations are their own inverses (180 deg rotations, up to sign).
    q = quat_mul(quat_mul(_Q_ENU_TO_NED, np.asarray(q_wxyz, dtype=np.float64)), _Q_FLU_TO_FRD)
    return q if q[0] >= 0.0 else -q


def quat_to_euler_zyx(q_wxyz: ArrayLike) -> tuple[float, float, float]:
    """(roll, pitch, yaw) in rad of a quaternion, Tait-Bryan z-y'-x'' as MAVLink ATTITUDE uses."""
    w, x, y, z = (float(c) for c in np.asarray(q_wxyz, dtype=np.float64))
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def quat_from_yaw_ned(yaw_rad: float) -> FloatArray:
    """Level attitude with heading yaw (NED, clockwise from north) as an ENU/FLU quaternion."""
    h = 0.5 * yaw_rad
    return quat_ned_frd_to_enu_flu(np.array([math.cos(h), 0.0, 0.0, math.sin(h)]))


def local_ned_to_global(
    ned_m: ArrayLike, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED position around home (PX4's projection)."""
    n, e, d = (float(c) for c in np.asarray(ned_m, dtype=np.float64))
    lat0 = math.radians(home_lat_deg)
    lon0 = math.radians(home_lon_deg)
    x_rad = n / EARTH_RADIUS_M
    y_rad = e / EARTH_RADIUS_M
    c = math.hypot(x_rad, y_rad)
    if c < 1e-12:
        return home_lat_deg, home_lon_deg, home_alt_m - d
    sin_c, cos_c = math.sin(c), math.cos(c)
    lat = math.asin(cos_c * math.sin(lat0) + x_rad * sin_c * math.cos(lat0) / c)
    lon = lon0 + math.atan2(
        y_rad * sin_c, c * math.cos(lat0) * cos_c - x_rad * math.sin(lat0) * sin_c
    )
    return math.degrees(lat), math.degrees(lon), home_alt_m - d
