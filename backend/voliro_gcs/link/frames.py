"""The ground station's only conversion between MAVLink frames and ours (docs/conventions.md).

Inside the ground station (typed state, recordings, reports, setpoints): world ENU (x east,
y north, z up; origin at the take-off point), body FLU, quaternions wxyz body -> world.
On MAVLink (PX4 and voliro-sim alike): local NED and body FRD.

    ENU -> NED: (x, y, z) -> (y, x, -z)          (the map is its own inverse)
    FLU -> FRD: (x, y, z) -> (x, -y, -z)         (likewise)
    q_ned_frd = q(ENU->NED) * q_enu_flu * q(FLU->FRD)

Plain-float versions (tuples) are what the receive path uses: one MAVLink message at a time,
where building numpy arrays would cost more than the arithmetic.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]
# A 3- or 4-vector: tuple, list or numpy array.
VecLike = Sequence[float] | NDArray[np.floating[Any]]

_S = math.sqrt(0.5)
# ENU -> NED as a rotation: 180 deg about (1, 1, 0)/sqrt 2, wxyz.
Q_ENU_TO_NED: Quat = (0.0, _S, _S, 0.0)
# FLU <-> FRD body frames: 180 deg about x, wxyz.
Q_FLU_TO_FRD: Quat = (0.0, 1.0, 0.0, 0.0)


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


# PX4's spherical Earth radius for its local <-> global projection (as voliro_sim's frames).
EARTH_RADIUS_M = 6371000.0


def global_to_local_ned(
    lat_deg: float,
    lon_deg: float,
    alt_amsl_m: float,
    home_lat_deg: float,
    home_lon_deg: float,
    home_alt_amsl_m: float,
) -> Vec3:
    """Local NED (m) of a global position around home: PX4's azimuthal equidistant projection
    (map_projection_project), the inverse of the simulator's ``local_ned_to_global``."""
    lat, lon = math.radians(lat_deg), math.radians(lon_deg)
    lat0, lon0 = math.radians(home_lat_deg), math.radians(home_lon_deg)
    cos_dlon = math.cos(lon - lon0)
    cos_c = math.sin(lat0) * math.sin(lat) + math.cos(lat0) * math.cos(lat) * cos_dlon
    c = math.acos(max(-1.0, min(1.0, cos_c)))
    k = 1.0 if c < 1e-12 else c / math.sin(c)
    north = k * (math.cos(lat0) * math.sin(lat) - math.sin(lat0) * math.cos(lat) * cos_dlon)
    east = k * math.cos(lat) * math.sin(lon - lon0)
    return (north * EARTH_RADIUS_M, east * EARTH_RADIUS_M, home_alt_amsl_m - alt_amsl_m)
