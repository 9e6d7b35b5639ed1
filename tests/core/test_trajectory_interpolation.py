"""Interpolation of voliro_core.trajectory: keyframes hit, C2 continuity, derivatives consistent
with finite differences, shorter arc for q / -q, hold outside, compiled path == numpy path."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import CubicSpline
from voliro_core.so3 import quat_from_axis_angle, quat_mul
from voliro_core.trajectory import Trajectory, TrajectoryError
from voliro_core.trajectory import so3_chart as ch

RNG_SEED = 7


def _smooth_random_trajectory(n_keyframes: int = 9, seed: int = RNG_SEED) -> Trajectory:
    """Keyframes 1.5-3 s apart, gentle position steps, attitudes up to ~60 deg per step about
    varying axes, some quaternions negated (same attitude)."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(1.5, 3.0, n_keyframes - 1))])
    p = np.cumsum(rng.normal(scale=0.4, size=(n_keyframes, 3)), axis=0)
    q = [np.array([1.0, 0.0, 0.0, 0.0])]
    for _ in range(n_keyframes - 1):
        step = quat_from_axis_angle(rng.normal(size=3), rng.uniform(0.2, 1.0))
        q.append(quat_mul(q[-1], step))
    qa = np.array(q)
    qa[2::3] *= -1.0
    return Trajectory(t, p, qa, name="random")


def _dense(traj: Trajectory, n: int = 40001) -> tuple[np.ndarray, float]:
    ts = np.linspace(0.0, traj.duration_s, n)
    return ts, float(ts[1] - ts[0])


def test_trajectory_sample_at_keyframes_returns_keyframe_pose() -> None:
    traj = _smooth_random_trajectory()
    s = traj.sample_many(traj.t_s)
    np.testing.assert_allclose(s.position_m, traj.position_m, atol=1e-12)
    # same attitude up to sign (q and -q)
    dots = np.abs(np.einsum("ij,ij->i", s.quat_wxyz, traj.quat_wxyz))
    np.testing.assert_allclose(dots, 1.0, atol=1e-12)


def test_trajectory_linear_derivatives_match_finite_differences() -> None:
    traj = _smooth_random_trajectory()
    ts, dt = _dense(traj)
    s = traj.sample_many(ts)
    v_fd = np.gradient(s.position_m, dt, axis=0)
    a_fd = np.gradient(s.velocity_m_s, dt, axis=0)
    assert np.abs(v_fd - s.velocity_m_s)[1:-1].max() < 1e-5
    assert np.abs(a_fd - s.acceleration_m_s2)[1:-1].max() < 5e-3


def test_trajectory_angular_velocity_matches_quaternion_derivative() -> None:
    traj = _smooth_random_trajectory()
    ts, dt = _dense(traj)
    s = traj.sample_many(ts)
    q_dot = np.gradient(s.quat_wxyz, dt, axis=0)
    # q_dot = 1/2 q * (0, omega_body)  =>  omega_body = vec(2 q^* q_dot)
    w_fd = 2.0 * ch.quat_mul(ch.quat_conj(s.quat_wxyz), q_dot)[:, 1:]
    assert np.abs(w_fd - s.angular_velocity_rad_s)[1:-1].max() < 1e-5
    wd_fd = np.gradient(s.angular_velocity_rad_s, dt, axis=0)
    assert np.abs(wd_fd - s.angular_acceleration_rad_s2)[1:-1].max() < 5e-3


def test_trajectory_derivatives_are_continuous_across_keyframes() -> None:
    traj = _smooth_random_trajectory()
    eps = 1e-7
    inner = traj.t_s[1:-1]
    left, right = traj.sample_many(inner - eps), traj.sample_many(inner + eps)
    for name in (
        "velocity_m_s",
        "acceleration_m_s2",
        "angular_velocity_rad_s",
        "angular_acceleration_rad_s2",
    ):
        jump = np.abs(getattr(left, name) - getattr(right, name)).max()
        assert jump < 1e-4, (name, jump)
    q_jump = np.abs(left.quat_wxyz - right.quat_wxyz).max()  # sign-continuous output too
    assert q_jump < 1e-6


def test_trajectory_negated_quaternion_takes_shorter_arc() -> None:
    q0 = np.array([1.0, 0.0, 0.0, 0.0])
    q1 = quat_from_axis_angle([0.0, 0.0, 1.0], np.radians(30.0))
    traj = Trajectory([0.0, 3.0], np.zeros((2, 3)), [q0, -q1])
    s = traj.sample_many(np.linspace(0.0, 3.0, 301))
    w_z = s.angular_velocity_rad_s[:, 2]
    assert (w_z >= -1e-12).all()  # +30 deg about z, never the 330 deg way round
    total_rad = np.trapezoid(w_z, s.t_s)
    assert total_rad == pytest.approx(np.radians(30.0), rel=1e-4)


def test_trajectory_rest_to_rest_segment_is_minimum_jerk() -> None:
    traj = Trajectory([0.0, 2.0], [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], [[1, 0, 0, 0]] * 2)
    s = traj.sample_many([0.0, 1.0, 2.0])
    np.testing.assert_allclose(s.velocity_m_s[[0, 2]], 0.0, atol=1e-12)
    np.testing.assert_allclose(s.acceleration_m_s2[[0, 2]], 0.0, atol=1e-12)
    assert s.velocity_m_s[1, 0] == pytest.approx(1.875 * 1.0 / 2.0)  # min-jerk peak speed


def test_trajectory_repeated_keyframe_holds_still() -> None:
    p = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0], [1.0, 0.0, 1.0], [2.0, 0.0, 1.0]]
    traj = Trajectory([0.0, 2.0, 4.0, 6.0], p, [[1, 0, 0, 0]] * 4)
    s = traj.sample_many(np.linspace(2.0, 4.0, 51))
    np.testing.assert_allclose(s.position_m[:, 0], 1.0, atol=1e-12)
    np.testing.assert_allclose(s.velocity_m_s, 0.0, atol=1e-12)


def test_trajectory_repeated_attitude_with_rounding_holds_still() -> None:
    q_a = [0.7071068, 0.0, 0.0, 0.7071068]  # 90 deg yaw, written to 7 decimals
    q_b = [0.70710678, 0.0, 0.0, 0.70710678]
    q = [[1, 0, 0, 0], q_a, q_b, [1, 0, 0, 0]]
    traj = Trajectory([0.0, 3.0, 6.0, 9.0], [[0, 0, 1.5]] * 4, q)
    s = traj.sample_many(np.linspace(3.0, 6.0, 31))
    np.testing.assert_allclose(s.angular_velocity_rad_s, 0.0, atol=1e-9)


def test_trajectory_given_velocities_are_honoured() -> None:
    v = [[0.0, 0.0, 0.0], [0.5, 0.2, 0.0], [0.0, 0.0, 0.0]]
    w = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [0.0, 0.0, 0.0]]
    q = [quat_from_axis_angle([0, 0, 1], a) for a in (0.0, 0.3, 0.6)]
    traj = Trajectory([0.0, 2.0, 4.0], [[0, 0, 1], [1, 0.3, 1], [2, 0.5, 1]], q, v, w)
    sp = traj.sample(2.0)
    np.testing.assert_allclose(sp.velocity_m_s, v[1], atol=1e-12)
    np.testing.assert_allclose(sp.angular_velocity_rad_s, w[1], atol=1e-12)


def test_trajectory_sample_outside_range_holds_end_pose_at_rest() -> None:
    traj = _smooth_random_trajectory()
    before, after = traj.sample(-1.0), traj.sample(traj.duration_s + 5.0)
    np.testing.assert_allclose(before.position_m, traj.position_m[0], atol=1e-12)
    np.testing.assert_allclose(after.position_m, traj.position_m[-1], atol=1e-12)
    for sp in (before, after):
        for x in (
            sp.velocity_m_s,
            sp.acceleration_m_s2,
            sp.angular_velocity_rad_s,
            sp.angular_acceleration_rad_s2,
        ):
            np.testing.assert_array_equal(x, 0.0)
    assert abs(float(after.quat_wxyz @ traj.quat_wxyz[-1])) == pytest.approx(1.0)


def test_trajectory_compiled_sample_matches_vectorised_samples() -> None:
    traj = _smooth_random_trajectory()
    ts = np.concatenate(
        [[-0.5], np.linspace(0.0, traj.duration_s, 97), traj.t_s, [traj.duration_s + 1]]
    )
    many = traj.sample_many_numpy(ts)
    compiled = traj.sample_many(ts)
    for name in ("position_m", "velocity_m_s", "acceleration_m_s2", "quat_wxyz"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(many, name), atol=1e-10)
    for name in ("angular_velocity_rad_s", "angular_acceleration_rad_s2"):
        np.testing.assert_allclose(getattr(compiled, name), getattr(many, name), atol=1e-10)
    for i, t in enumerate(ts):
        sp = traj.sample(float(t))
        np.testing.assert_allclose(sp.position_m, many.position_m[i], atol=1e-12)
        np.testing.assert_allclose(sp.velocity_m_s, many.velocity_m_s[i], atol=1e-12)
        np.testing.assert_allclose(sp.acceleration_m_s2, many.acceleration_m_s2[i], atol=1e-10)
        np.testing.assert_allclose(sp.quat_wxyz, many.quat_wxyz[i], atol=1e-12)
        np.testing.assert_allclose(
            sp.angular_velocity_rad_s, many.angular_velocity_rad_s[i], atol=1e-12
        )
        np.testing.assert_allclose(
            sp.angular_acceleration_rad_s2, many.angular_acceleration_rad_s2[i], atol=1e-10
        )


def test_trajectory_times_are_shifted_to_start_at_zero() -> None:
    traj = Trajectory([10.0, 12.0], [[0, 0, 1], [1, 0, 1]], [[1, 0, 0, 0]] * 2)
    assert traj.duration_s == pytest.approx(2.0)
    assert traj.t_s[0] == 0.0


def test_trajectory_half_turn_between_keyframes_is_rejected() -> None:
    q1 = quat_from_axis_angle([0.0, 1.0, 0.0], np.pi)
    with pytest.raises(TrajectoryError) as e:
        Trajectory([0.0, 5.0], np.zeros((2, 3)), [[1, 0, 0, 0], q1])
    assert e.value.issues[0].index == 1
    assert "shorter arc" in e.value.issues[0].message


def test_so3_chart_inverse_jacobian_inverts_jacobian() -> None:
    rng = np.random.default_rng(RNG_SEED)
    phi = rng.normal(size=(200, 3))
    phi *= (rng.uniform(0.0, np.pi, 200) / np.linalg.norm(phi, axis=1))[:, None]
    phi[:5] *= 1e-5  # series branch
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(ch.jr_inv_apply(phi, ch.jr_apply(phi, v)), v, atol=1e-9)


def test_trajectory_sample_non_finite_time_is_rejected() -> None:
    traj = _smooth_random_trajectory()
    with pytest.raises(ValueError, match="finite"):
        traj.sample(float("nan"))
    with pytest.raises(ValueError, match="finite"):
        traj.sample_many([0.0, float("inf")])


def test_trajectory_interior_segments_are_the_clamped_cubic_spline() -> None:
    rng = np.random.default_rng(RNG_SEED)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 2.0, 7))])
    p = rng.normal(size=(8, 3))
    traj = Trajectory(t, p, [[1.0, 0.0, 0.0, 0.0]] * 8)
    spline = CubicSpline(t, p, bc_type="clamped")
    ts = np.linspace(t[1], t[-2], 500)  # the end segments differ: zero acceleration at rest
    s = traj.sample_many(ts)
    np.testing.assert_allclose(s.position_m, spline(ts), atol=1e-9)
    np.testing.assert_allclose(s.velocity_m_s, spline(ts, 1), atol=1e-9)
    np.testing.assert_allclose(s.acceleration_m_s2, spline(ts, 2), atol=1e-8)


def test_trajectory_dense_circle_feed_forward_is_accurate() -> None:
    """A 1 m circle at 1 rad/s sampled at 10 Hz, yaw following, with a slow roll wobble:
    centripetal acceleration and body rates match the analytic ones."""
    t = np.arange(0.0, 20.001, 0.1)
    p = np.stack([np.cos(t), np.sin(t), np.full_like(t, 1.5)], axis=1)
    roll = 0.3 * np.sin(0.5 * t)
    q = [
        quat_mul(quat_from_axis_angle([0, 0, 1], a), quat_from_axis_angle([1, 0, 0], r))
        for a, r in zip(t, roll, strict=True)
    ]
    traj = Trajectory(t, p, q)
    ts = np.linspace(3.0, 17.0, 1000)
    s = traj.sample_many(ts)
    np.testing.assert_allclose(np.linalg.norm(s.acceleration_m_s2, axis=1), 1.0, atol=2e-3)
    r, rd, rdd = 0.3 * np.sin(0.5 * ts), 0.15 * np.cos(0.5 * ts), -0.075 * np.sin(0.5 * ts)
    # R = Rz(t) Rx(r): omega_body = [r', sin r, cos r]
    w = np.stack([rd, np.sin(r), np.cos(r)], axis=1)
    wd = np.stack([rdd, np.cos(r) * rd, -np.sin(r) * rd], axis=1)
    np.testing.assert_allclose(s.angular_velocity_rad_s, w, atol=1e-3)
    np.testing.assert_allclose(s.angular_acceleration_rad_s2, wd, atol=2e-2)
