"""frames.py: the simulator's only ENU/FLU <-> NED/FRD conversion (docs/conventions.md)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.so3 import quat_from_axis_angle, quat_to_rot

RNG = np.random.default_rng(7)


def _random_quats(n: int) -> list[np.ndarray]:
    q = RNG.normal(size=(n, 4))
    return [v / np.linalg.norm(v) for v in q]


def test_frames_vector_round_trip_identity() -> None:
    for v in RNG.normal(size=(20, 3)):
        np.testing.assert_allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
        np.testing.assert_allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)


def test_frames_enu_to_ned_axes_match_convention() -> None:
    # ENU x east, y north, z up -> NED (north, east, down).
    np.testing.assert_allclose(frames.enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.flu_to_frd([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])


def test_frames_quaternion_round_trip_same_rotation() -> None:
    for q in _random_quats(30):
        back = frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q))
        # q and -q are the same attitude.
        assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-12


def test_frames_quaternion_rotates_vectors_consistently() -> None:
    # R_ned_frd v_frd must equal enu_to_ned(R_enu_flu frd_to_flu(v_frd)).
    for q in _random_quats(20):
        q_ned = frames.quat_enu_flu_to_ned_frd(q)
        v_frd = RNG.normal(size=3)
        lhs = quat_to_rot(q_ned) @ v_frd
        rhs = frames.enu_to_ned(quat_to_rot(q) @ frames.frd_to_flu(v_frd))
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_frames_identity_enu_attitude_is_yaw_90_deg_in_ned() -> None:
    # Body x along east: heading 90 deg clockwise from north.
    roll, pitch, yaw = frames.quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd([1, 0, 0, 0]))
    assert roll == pytest.approx(0.0, abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert yaw == pytest.approx(math.pi / 2)


def test_frames_yaw_ned_quaternion_heading_matches() -> None:
    for yaw_deg in (-170.0, -30.0, 0.0, 45.0, 120.0):
        q = frames.quat_from_yaw_ned(math.radians(yaw_deg))
        _, _, yaw = frames.quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd(q))
        assert math.degrees(yaw) == pytest.approx(yaw_deg, abs=1e-9)


def test_frames_euler_of_roll_about_body_x() -> None:
    q = quat_from_axis_angle([1.0, 0.0, 0.0], 0.3)
    roll, pitch, yaw = frames.quat_to_euler_zyx(q)
    assert (roll, pitch, yaw) == pytest.approx((0.3, 0.0, 0.0))


def test_frames_wrench_flips_force_and_torque() -> None:
    w = frames.wrench_flu_to_frd([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    np.testing.assert_allclose(w, [1.0, -2.0, -3.0, 4.0, -5.0, -6.0])


def test_frames_global_projection_north_east_offsets() -> None:
    lat0, lon0, alt0 = 47.397742, 8.545594, 488.0
    lat, lon, alt = frames.local_ned_to_global([0.0, 0.0, -2.0], lat0, lon0, alt0)
    assert (lat, lon, alt) == pytest.approx((lat0, lon0, 490.0))
    lat, lon, _ = frames.local_ned_to_global([111.19, 0.0, 0.0], lat0, lon0, alt0)
    assert lat - lat0 == pytest.approx(0.001, rel=1e-3)  # 1 mdeg of latitude ~ 111.19 m
    lat, lon, _ = frames.local_ned_to_global([0.0, 100.0, 0.0], lat0, lon0, alt0)
    east_m = math.radians(lon - lon0) * frames.EARTH_RADIUS_M * math.cos(math.radians(lat0))
    assert east_m == pytest.approx(100.0, rel=1e-6)
