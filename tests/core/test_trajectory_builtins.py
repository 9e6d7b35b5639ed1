"""Built-in trajectories: names, start and end at rest at hover, indoor speeds and rates."""

from __future__ import annotations

import numpy as np
import pytest
from voliro_core.so3 import quat_to_rot
from voliro_core.trajectory import BUILTIN_TRAJECTORIES, HOVER_POSITION_M, builtin_trajectory

PEAK_SPEED_M_S = 1.0
PEAK_RATE_RAD_S = 1.0


def test_builtin_names_match_the_contract() -> None:
    assert BUILTIN_TRAJECTORIES == (
        "hover",
        "paper-translation",
        "paper-rotation",
        "paper-flip",
        "paper-singular-translation",
        "paper-cartwheel",
    )


def test_builtin_unknown_name_lists_choices() -> None:
    with pytest.raises(ValueError, match="paper-flip"):
        builtin_trajectory("backflip")


@pytest.mark.parametrize("name", BUILTIN_TRAJECTORIES)
def test_builtin_starts_and_ends_at_rest_at_hover(name: str) -> None:
    traj = builtin_trajectory(name)
    assert traj.name == name
    assert 15.0 <= traj.duration_s <= 40.0
    for t in (0.0, traj.duration_s):
        sp = traj.sample(t)
        np.testing.assert_allclose(sp.position_m, HOVER_POSITION_M, atol=1e-12)
        np.testing.assert_allclose(quat_to_rot(sp.quat_wxyz), np.eye(3), atol=1e-9)
        for x in (
            sp.velocity_m_s,
            sp.acceleration_m_s2,
            sp.angular_velocity_rad_s,
            sp.angular_acceleration_rad_s2,
        ):
            np.testing.assert_allclose(x, 0.0, atol=1e-12)


@pytest.mark.parametrize("name", BUILTIN_TRAJECTORIES)
def test_builtin_stays_within_indoor_speeds_and_rates(name: str) -> None:
    traj = builtin_trajectory(name)
    s = traj.sample_many(traj.times(100.0))
    assert np.linalg.norm(s.velocity_m_s, axis=1).max() <= PEAK_SPEED_M_S
    assert np.linalg.norm(s.angular_velocity_rad_s, axis=1).max() <= PEAK_RATE_RAD_S


def test_builtin_flip_turns_a_full_revolution_about_body_y() -> None:
    traj = builtin_trajectory("paper-flip")
    s = traj.sample_many(traj.times(500.0))
    w = s.angular_velocity_rad_s
    np.testing.assert_allclose(w[:, [0, 2]], 0.0, atol=1e-9)
    assert np.trapezoid(w[:, 1], s.t_s) == pytest.approx(2 * np.pi, rel=1e-4)


def test_builtin_cartwheel_passes_every_arm_through_gravity() -> None:
    traj = builtin_trajectory("paper-cartwheel")
    s = traj.sample_many(traj.times(100.0))
    R = np.array([quat_to_rot(q) for q in s.quat_wxyz])
    down_b = np.einsum("nji,j->ni", R, np.array([0.0, 0.0, -1.0]))  # gravity direction in body
    gamma = np.radians(np.arange(6) * 60.0)
    arms = np.stack([np.cos(gamma), np.sin(gamma), np.zeros(6)], axis=1)
    closest_deg = np.degrees(np.arccos(np.clip(np.abs(down_b @ arms.T), 0, 1))).min(axis=0)
    assert (closest_deg < 1.0).all()


def test_builtin_singular_translation_moves_with_an_arm_vertical() -> None:
    traj = builtin_trajectory("paper-singular-translation")
    s = traj.sample_many(traj.times(50.0))
    moving = np.linalg.norm(s.velocity_m_s, axis=1) > 1e-6
    x_b_world = np.array([quat_to_rot(q)[:, 0] for q in s.quat_wxyz[moving]])
    np.testing.assert_allclose(np.abs(x_b_world[:, 2]), 1.0, atol=1e-9)  # arm 1 along gravity
    assert np.ptp(s.position_m[:, 0]) == pytest.approx(1.0) and np.ptp(
        s.position_m[:, 1]
    ) == pytest.approx(1.0)
