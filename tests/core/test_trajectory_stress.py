"""The stress set: named like the built-ins, at rest at hover at both ends, through the passages
it is named for, and flyable by the envelope (``validate_trajectory``: speed, acceleration and
rate limits, force/torque envelope, the tilt-rate limit)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_to_euler_zyx_array, quat_to_rot
from voliro_core.trajectory import (
    BUILTIN_TRAJECTORIES,
    HOVER_POSITION_M,
    STRESS_TRAJECTORIES,
    builtin_trajectory,
    validate_trajectory,
)

MODEL = VehicleModel.default()
RATE_HZ = 250.0


def test_stress_names_resolve_but_stay_out_of_the_builtin_list() -> None:
    assert STRESS_TRAJECTORIES == ("stress-sweep-arm-axis", "stress-sweep-zb-plane",
                                   "stress-diagonal-flip", "stress-tumble", "stress-gimbal-lock")
    assert not set(STRESS_TRAJECTORIES) & set(BUILTIN_TRAJECTORIES)
    for name in STRESS_TRAJECTORIES:
        assert builtin_trajectory(name).name == name
    with pytest.raises(ValueError, match="stress-tumble"):
        builtin_trajectory("stress-backflip")


@pytest.mark.parametrize("name", STRESS_TRAJECTORIES)
def test_stress_trajectory_is_within_the_envelope(name: str) -> None:
    issues = validate_trajectory(builtin_trajectory(name), MODEL)
    assert issues == [], [i.message for i in issues[:5]]


@pytest.mark.parametrize("name", STRESS_TRAJECTORIES)
def test_stress_trajectory_starts_and_ends_at_rest_at_hover(name: str) -> None:
    traj = builtin_trajectory(name)
    for t in (0.0, traj.duration_s):
        sp = traj.sample(t)
        np.testing.assert_allclose(sp.position_m, HOVER_POSITION_M, atol=1e-12)
        np.testing.assert_allclose(quat_to_rot(sp.quat_wxyz), np.eye(3), atol=1e-9)
        for x in (sp.velocity_m_s, sp.acceleration_m_s2, sp.angular_velocity_rad_s):
            np.testing.assert_allclose(x, 0.0, atol=1e-9)


def _samples(name: str):  # type: ignore[no-untyped-def]
    traj = builtin_trajectory(name)
    return traj.sample_many(traj.times(RATE_HZ))


def test_sweeps_put_gravity_on_an_arm_axis_and_into_the_zb_plane() -> None:
    for name, arm_axis in (("stress-sweep-arm-axis", True), ("stress-sweep-zb-plane", False)):
        s = _samples(name)
        # gravity in the body frame: R^T e_z = the third row of R
        g_b = np.array([quat_to_rot(q)[2] for q in s.quat_wxyz])
        assert np.abs(g_b[:, 2]).min() < 1e-6  # in the z_b-plane
        on_arm = np.abs(g_b @ MODEL.arm_axes.T).max()
        assert (on_arm > 1.0 - 1e-9) == arm_axis
        assert np.linalg.norm(s.angular_velocity_rad_s, axis=1).max() > 1.5  # fast


def test_tumble_passes_the_quaternion_sign_flip() -> None:
    s = _samples("stress-tumble")
    w = s.quat_wxyz[:, 0]
    assert w.min() < -0.99 and w.max() > 0.99  # q -> -q over the turn, w = 0 on the way
    axis = np.array([1.0, 2.0, 3.0]) / math.sqrt(14.0)
    moving = np.linalg.norm(s.angular_velocity_rad_s, axis=1) > 1e-3
    np.testing.assert_allclose(
        s.angular_velocity_rad_s[moving] / np.linalg.norm(s.angular_velocity_rad_s[moving],
                                                         axis=1)[:, None], axis[None].repeat(
            moving.sum(), 0), atol=1e-6)


def test_diagonal_flip_turns_a_full_circle_about_the_diagonal() -> None:
    s = _samples("stress-diagonal-flip")
    turned = np.trapezoid(np.linalg.norm(s.angular_velocity_rad_s, axis=1), s.t_s)
    assert math.isclose(turned, 2.0 * math.pi, rel_tol=1e-3)
    moving = np.linalg.norm(s.angular_velocity_rad_s, axis=1) > 1e-3
    assert np.abs(s.angular_velocity_rad_s[moving, 2]).max() < 1e-9  # horizontal axis


def test_gimbal_lock_passes_pitch_90_deg() -> None:
    s = _samples("stress-gimbal-lock")
    pitch = quat_to_euler_zyx_array(s.quat_wxyz)[:, 1]
    assert math.degrees(np.abs(pitch).max()) > 89.5  # at the lock (sampled at 250 Hz) ...
    z_b_up = np.array([quat_to_rot(q)[2, 2] for q in s.quat_wxyz])
    assert z_b_up.min() < -0.4  # ... and through it: z_b turns past the horizontal (120 deg)
