"""voliro_core.mavlink.frames: the one NED/FRD <-> ENU/FLU conversion, scalar and array paths,
and PX4's local <-> global projection."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.mavlink import frames
from voliro_core.so3 import quat_from_axis_angle, quat_to_euler_zyx, quat_to_rot

RNG = np.random.default_rng(7)


def _random_quats(n: int) -> list[np.ndarray]:
    q = RNG.normal(size=(n, 4))
    return [v / np.linalg.norm(v) for v in q]


def test_frames_vector_round_trip_identity() -> None:
    for v in RNG.normal(size=(20, 3)):
        np.testing.assert_allclose(frames.ned_to_enu_array(frames.enu_to_ned_array(v)), v)
        np.testing.assert_allclose(frames.frd_to_flu_array(frames.flu_to_frd_array(v)), v)


def test_frames_enu_to_ned_axes_match_convention() -> None:
    # ENU x east, y north, z up -> NED (north, east, down).
    np.testing.assert_allclose(frames.enu_to_ned_array([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    np.testing.assert_allclose(frames.flu_to_frd_array([1.0, 2.0, 3.0]), [1.0, -2.0, -3.0])


def test_frames_quaternion_round_trip_same_rotation() -> None:
    for q in _random_quats(30):
        back = frames.quat_ned_frd_to_enu_flu_array(frames.quat_enu_flu_to_ned_frd_array(q))
        # q and -q are the same attitude.
        assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-12


def test_frames_quaternion_rotates_vectors_consistently() -> None:
    # R_ned_frd v_frd must equal enu_to_ned(R_enu_flu frd_to_flu(v_frd)).
    for q in _random_quats(20):
        q_ned = frames.quat_enu_flu_to_ned_frd_array(q)
        v_frd = RNG.normal(size=3)
        lhs = quat_to_rot(q_ned) @ v_frd
        rhs = frames.enu_to_ned_array(quat_to_rot(q) @ frames.frd_to_flu_array(v_frd))
        np.testing.assert_allclose(lhs, rhs, atol=1e-12)


def test_frames_identity_enu_attitude_is_yaw_90_deg_in_ned() -> None:
    # Body x along east: heading 90 deg clockwise from north.
    roll, pitch, yaw = quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd_array([1, 0, 0, 0]))
    assert roll == pytest.approx(0.0, abs=1e-12)
    assert pitch == pytest.approx(0.0, abs=1e-12)
    assert yaw == pytest.approx(math.pi / 2)


def test_frames_yaw_ned_quaternion_heading_matches() -> None:
    for yaw_deg in (-170.0, -30.0, 0.0, 45.0, 120.0):
        q = frames.quat_from_yaw_ned(math.radians(yaw_deg))
        _, _, yaw = quat_to_euler_zyx(frames.quat_enu_flu_to_ned_frd_array(q))
        assert math.degrees(yaw) == pytest.approx(yaw_deg, abs=1e-9)


def test_frames_euler_of_roll_about_body_x() -> None:
    q = quat_from_axis_angle([1.0, 0.0, 0.0], 0.3)
    roll, pitch, yaw = quat_to_euler_zyx(q)
    assert (roll, pitch, yaw) == pytest.approx((0.3, 0.0, 0.0))


def test_frames_wrench_flips_force_and_torque() -> None:
    w = frames.wrench_flu_to_frd_array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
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


# --- scalar path (the ground station's receive path) and its agreement with the array path ---

SCALAR_RNG = np.random.default_rng(7)


def _random_quats_list(n: int) -> list[np.ndarray]:
    qs = SCALAR_RNG.normal(size=(n, 4))
    return [q / np.linalg.norm(q) for q in qs]


def test_frames_world_vector_east_becomes_ned_y() -> None:
    assert frames.enu_to_ned((1.0, 0.0, 0.0)) == (0.0, 1.0, -0.0)
    assert frames.enu_to_ned((0.0, 0.0, 2.0)) == (0.0, 0.0, -2.0)  # up is -down


def test_frames_vectors_round_trip_exactly() -> None:
    for v in SCALAR_RNG.normal(size=(50, 3)):
        assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
        assert np.allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)
    w = SCALAR_RNG.normal(size=6)
    assert np.allclose(frames.wrench_frd_to_flu(frames.wrench_flu_to_frd(w)), w)


def test_frames_quaternion_round_trip_same_attitude() -> None:
    for q in _random_quats_list(100):
        back = np.array(frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q)))
        assert abs(abs(float(back @ q)) - 1.0) < 1e-12  # q or -q


def test_frames_identity_enu_attitude_is_yaw_90_in_ned() -> None:
    # Body forward along east = heading 90 deg clockwise from north, FRD z down.
    q = frames.quat_enu_flu_to_ned_frd((1.0, 0.0, 0.0, 0.0))
    expected = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    assert np.allclose(q, expected)


@pytest.mark.parametrize("seed", range(5))
def test_frames_scalar_quaternion_rotates_vectors_consistently(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q_enu = quat_from_axis_angle(rng.normal(size=3), float(rng.uniform(-3, 3)))
    v_flu = rng.normal(size=3)
    world_enu = quat_to_rot(q_enu) @ v_flu
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    world_ned = quat_to_rot(q_ned) @ np.array(frames.flu_to_frd(v_flu))
    assert np.allclose(frames.enu_to_ned(world_enu), world_ned)


def test_frames_scalar_and_array_paths_agree() -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(20, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    v = rng.normal(size=(20, 3))
    w = rng.normal(size=(20, 6))
    np.testing.assert_allclose(
        frames.quat_enu_flu_to_ned_frd_array(q),
        [frames.quat_enu_flu_to_ned_frd(x) for x in q],
        atol=1e-15,
    )
    np.testing.assert_allclose(
        frames.quat_ned_frd_to_enu_flu_array(q),
        [frames.quat_ned_frd_to_enu_flu(x) for x in q],
        atol=1e-15,
    )
    np.testing.assert_array_equal(frames.enu_to_ned_array(v), [frames.enu_to_ned(x) for x in v])
    np.testing.assert_array_equal(frames.ned_to_enu_array(v), [frames.ned_to_enu(x) for x in v])
    np.testing.assert_array_equal(frames.flu_to_frd_array(v), [frames.flu_to_frd(x) for x in v])
    np.testing.assert_array_equal(frames.frd_to_flu_array(v), [frames.frd_to_flu(x) for x in v])
    np.testing.assert_array_equal(
        frames.wrench_flu_to_frd_array(w), [frames.wrench_flu_to_frd(x) for x in w]
    )
    np.testing.assert_array_equal(
        frames.wrench_frd_to_flu_array(w), [frames.wrench_frd_to_flu(x) for x in w]
    )
