"""The one conversion between our frames and MAVLink's (docs/conventions.md), for both ends.

Inside the model, the simulator and the ground station: world ENU (x east, y north, z up;
origin at the take-off point), body FLU, quaternions wxyz body -> world. On MAVLink (and in
ULog onboard logs, as PX4 logs them): local NED and body FRD.

    ENU -> NED: (x, y, z) -> (y, x, -z)          (the map is its own inverse)
    FLU -> FRD: (x, y, z) -> (x, -y, -z)         (likewise)
    q_ned_frd = q(ENU->NED) * q_enu_flu * q(FLU->FRD)

Two paths of the same maps: the scalar one (tuples of floats) for one MAVLink message at a
time, where building numpy arrays costs more than the arithmetic (the ground station's receive
path), and the ``*_array`` one (numpy, any leading shape (..., 3) or (..., 4)) for the
simulator's state vectors and for whole recorded series. Tests check the two agree.

Also PX4's flat-earth projection of the local frame onto latitude/longitude around a fixed
home (``map_projection_project`` / ``reproject``, azimuthal equidistant) with its earth radius.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]
Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
# A 3- or 4-vector: tuple, list or numpy array.
VecLike = Sequence[float] | NDArray[np.floating[Any]]

# PX4 CONSTANTS_RADIUS_OF_EARTH (geo.h), used by its local <-> global map projection.
EARTH_RADIUS_M = 6371000.0

_S = math.sqrt(0.5)
# ENU -> NED as a rotation: 180 deg about (1, 1, 0)/sqrt 2, wxyz.
Q_ENU_TO_NED: Quat = (0.0, _S, _S, 0.0)
# FLU <-> FRD body frames: 180 deg about x, wxyz.
Q_FLU_TO_FRD: Quat = (0.0, 1.0, 0.0, 0.0)

_SIGN_ENU_NED: FloatArray = np.array([1.0, 1.0, -1.0])
_SIGN_FLU_FRD: FloatArray = np.array([1.0, -1.0, -1.0])
_SIGN_WRENCH: FloatArray = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])


# --- scalar path: one message at a time -------------------------------------------------------


def enu_to_ned(v: VecLike) -> Vec3:
    """A world vector (position, velocity, acceleration, force) ENU -> NED."""
    return (float(v[1]), float(v[0]), -float(v[2]))


def ned_to_enu(v: VecLike) -> Vec3:
    """A world vector NED -> ENU (the same swap: it is an involution)."""
    return (float(v[1]), float(v[0]), -float(v[2]))


def flu_to_frd(v: VecLike) -> Vec3:
    """A body vector (angular velocity, force, torque) FLU -> FRD."""
    return (float(v[0]), -float(v[1]), -float(v[2]))


def frd_to_flu(v: VecLike) -> Vec3:
    """A body vector FRD -> FLU (an involution)."""
    return (float(v[0]), -float(v[1]), -float(v[2]))


def wrench_frd_to_flu(w: VecLike) -> tuple[float, ...]:
    """A body wrench [Fx, Fy, Fz, Mx, My, Mz] FRD -> FLU: force and torque both flip y and z."""
    return (*frd_to_flu(w[0:3]), *frd_to_flu(w[3:6]))


def wrench_flu_to_frd(w: VecLike) -> tuple[float, ...]:
    """A body wrench FLU -> FRD (the same flip)."""
    return (*flu_to_frd(w[0:3]), *flu_to_frd(w[3:6]))


def _quat_mul(a: Sequence[float], b: Sequence[float]) -> Quat:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _positive_w(q: Quat) -> Quat:
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def quat_enu_flu_to_ned_frd(q_wxyz: VecLike) -> Quat:
    """Attitude body(FLU) -> world(ENU) as body(FRD) -> world(NED), wxyz with w >= 0."""
    q = tuple(float(c) for c in q_wxyz)
    return _positive_w(_quat_mul(_quat_mul(Q_ENU_TO_NED, q), Q_FLU_TO_FRD))


def quat_ned_frd_to_enu_flu(q_wxyz: VecLike) -> Quat:
    """Attitude body(FRD) -> world(NED) as body(FLU) -> world(ENU), wxyz with w >= 0.

    Both fixed rotations are 180 deg turns, their own inverses up to sign, so the formula is
    the same as the forward one.
    """
    q = tuple(float(c) for c in q_wxyz)
    return _positive_w(_quat_mul(_quat_mul(Q_ENU_TO_NED, q), Q_FLU_TO_FRD))


def quat_from_yaw_ned(yaw_rad: float) -> Quat:
    """Level attitude with heading yaw (NED, clockwise from north) as an ENU/FLU quaternion."""
    h = 0.5 * yaw_rad
    return quat_ned_frd_to_enu_flu((math.cos(h), 0.0, 0.0, math.sin(h)))


# --- array path: state vectors and whole series -----------------------------------------------


def enu_to_ned_array(v: ArrayLike) -> FloatArray:
    """World vectors (..., 3) ENU -> NED."""
    a = np.asarray(v, dtype=np.float64)
    return a[..., [1, 0, 2]] * _SIGN_ENU_NED


def ned_to_enu_array(v: ArrayLike) -> FloatArray:
    """World vectors (..., 3) NED -> ENU (an involution)."""
    return enu_to_ned_array(v)


def flu_to_frd_array(v: ArrayLike) -> FloatArray:
    """Body vectors (..., 3) FLU -> FRD."""
    return np.asarray(v, dtype=np.float64) * _SIGN_FLU_FRD


def frd_to_flu_array(v: ArrayLike) -> FloatArray:
    """Body vectors (..., 3) FRD -> FLU (an involution)."""
    return flu_to_frd_array(v)


def wrench_flu_to_frd_array(w: ArrayLike) -> FloatArray:
    """Body wrenches (..., 6) FLU -> FRD (force and torque both flip y, z)."""
    return np.asarray(w, dtype=np.float64) * _SIGN_WRENCH


def wrench_frd_to_flu_array(w: ArrayLike) -> FloatArray:
    """Body wrenches (..., 6) FRD -> FLU (the same flip)."""
    return wrench_flu_to_frd_array(w)


def quat_enu_flu_to_ned_frd_array(q_wxyz: ArrayLike) -> FloatArray:
    """Attitudes (..., 4) body(FLU) -> world(ENU) as body(FRD) -> world(NED), wxyz, w >= 0.

    q(ENU->NED) * q * q(FLU->FRD) written out: (w, x, y, z) -> -s (w + z, x + y, x - y, w - z)
    with s = sqrt(1/2); the overall sign is then chosen to make w >= 0.
    """
    q = np.asarray(q_wxyz, dtype=np.float64)
    w, x, y, z = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    out = _S * np.stack([w + z, x + y, x - y, w - z], axis=-1)
    return np.where(out[..., :1] >= 0.0, out, -out)


def quat_ned_frd_to_enu_flu_array(q_wxyz: ArrayLike) -> FloatArray:
    """Attitudes (..., 4) body(FRD) -> world(NED) as body(FLU) -> world(ENU) (same formula)."""
    return quat_enu_flu_to_ned_frd_array(q_wxyz)


# --- PX4's local <-> global projection --------------------------------------------------------


def local_ned_to_global(
    ned_m: VecLike, home_lat_deg: float, home_lon_deg: float, home_alt_m: float
) -> tuple[float, float, float]:
    """(lat_deg, lon_deg, alt_amsl_m) of a local NED position around home (PX4's
    map_projection_reproject)."""
    n, e, d = (float(c) for c in ned_m)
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


def global_to_local_ned(
    lat_deg: float,
    lon_deg: float,
    alt_amsl_m: float,
    home_lat_deg: float,
    home_lon_deg: float,
    home_alt_amsl_m: float,
) -> Vec3:
    """Local NED (m) of a global position around home (map_projection_project), the inverse of
    ``local_ned_to_global``."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(home_lat_deg), math.radians(home_lon_deg)
    cos_dlon = math.cos(lon - lon0)
    cos_c = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon
    c = math.acos(max(-1.0, min(1.0, cos_c)))
    k = 1.0 if c < 1e-12 else c / math.sin(c)
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon)
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return (north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, home_alt_amsl_m - alt_amsl_m)
