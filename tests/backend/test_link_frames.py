"""voliro_gcs.link.frames: the backend's only NED/FRD <-> ENU/FLU conversion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.so3 import quat_from_axis_angle, quat_to_rot
from voliro_gcs.link import frames

RNG = np.random.default_rng(7)


def _random_quats(n: int) -> list[np.ndarray]:
    qs = RNG.normal(size=(n, 4))
    return [q / np.linalg.norm(q) for q in qs]


def test_frames_world_vector_east_becomes_ned_y() -> None:
    assert frames.enu_to_ned((1.0, 0.0, 0.0)) == (0.0, 1.0, -0.0)
    assert frames.enu_to_ned((0.0, 0.0, 2.0)) == (0.0, 0.0, -2.0)  # up is -down


def test_frames_vectors_round_trip_exactly() -> None:
    for v in RNG.normal(size=(50, 3)):
        assert np.allclose(frames.ned_to_enu(frames.enu_to_ned(v)), v)
        assert np.allclose(frames.frd_to_flu(frames.flu_to_frd(v)), v)
    w = RNG.normal(size=6)
    assert np.allclose(frames.wrench_frd_to_flu(frames.wrench_flu_to_frd(w)), w)


def test_frames_quaternion_round_trip_same_attitude() -> None:
    for q in _random_quats(100):
        back = np.array(frames.quat_ned_frd_to_enu_flu(frames.quat_enu_flu_to_ned_frd(q)))
        assert abs(abs(float(back @ q)) - 1.0) < 1e-12  # q or -q


def test_frames_identity_enu_attitude_is_yaw_90_in_ned() -> None:
    # Body forward along east = heading 90 deg clockwise from north, FRD z down.
    q = frames.quat_enu_flu_to_ned_frd((1.0, 0.0, 0.0, 0.0))
    expected = (math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4))
    assert np.allclose(q, expected)


@pytest.mark.parametrize("seed", range(5))
def test_frames_quaternion_rotates_vectors_consistently(seed: int) -> None:
    rng = np.random.default_rng(seed)
    q_enu = quat_from_axis_angle(rng.normal(size=3), float(rng.uniform(-3, 3)))
    v_flu = rng.normal(size=3)
    world_enu = quat_to_rot(q_enu) @ v_flu
    q_ned = frames.quat_enu_flu_to_ned_frd(q_enu)
    world_ned = quat_to_rot(q_ned) @ np.array(frames.flu_to_frd(v_flu))
    assert np.allclose(frames.enu_to_ned(world_enu), world_ned)
