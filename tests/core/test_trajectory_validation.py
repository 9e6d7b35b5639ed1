"""validate_trajectory: built-ins pass; each limit is caught, naming the keyframe and limit."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from voliro_core.analysis import force_envelope_physical, torque_envelope_physical
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_from_axis_angle
from voliro_core.trajectory import (
    BUILTIN_TRAJECTORIES,
    HOVER_POSITION_M,
    Trajectory,
    TrajectoryLimits,
    builtin_trajectory,
    load_trajectory,
    validate_trajectory,
)
from voliro_core.trajectory.validation import combined_wrench_usage, feed_forward_wrench

EXAMPLES = Path(__file__).resolve().parents[2] / "docs" / "examples"
IDENTITY = [1.0, 0.0, 0.0, 0.0]
# Limits loose enough that only the check under test can fire.
LOOSE = TrajectoryLimits(
    max_speed_m_s=100.0,
    max_acceleration_m_s2=1000.0,
    max_angular_rate_rad_s=100.0,
    x_range_m=(-100.0, 100.0),
    y_range_m=(-100.0, 100.0),
    z_range_m=(-100.0, 100.0),
    envelope_fraction=100.0,
    tilt_rate_fraction=100.0,
)


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def _move(t_end_s: float, to_m: tuple[float, float, float], hold_s: float = 1.0) -> Trajectory:
    """Hover, one rest-to-rest move, hover."""
    p0 = np.array(HOVER_POSITION_M)
    p1 = np.array(to_m)
    t = [0.0, hold_s, hold_s + t_end_s, 2 * hold_s + t_end_s]
    return Trajectory(t, [p0, p0, p1, p1], [IDENTITY] * 4, np.zeros((4, 3)), np.zeros((4, 3)))


def _rotate(duration_s: float, axis: tuple[float, float, float], angle_deg: float) -> Trajectory:
    """Hover, rotate about a body axis and back, hover (keyframes < 180 deg apart)."""
    q1 = quat_from_axis_angle(axis, np.radians(angle_deg))
    p = [HOVER_POSITION_M] * 4
    t = [0.0, 1.0, 1.0 + duration_s, 1.0 + 2 * duration_s]
    return Trajectory(t, p, [IDENTITY, IDENTITY, q1, IDENTITY], np.zeros((4, 3)), np.zeros((4, 3)))


def _fields(issues: list) -> set[str]:  # type: ignore[type-arg]
    return {i.field for i in issues}


@pytest.mark.parametrize("name", BUILTIN_TRAJECTORIES)
def test_validate_builtin_passes_with_default_model(name: str, model: VehicleModel) -> None:
    issues = validate_trajectory(builtin_trajectory(name), model)
    assert issues == [], [str(i) for i in issues]


@pytest.mark.parametrize("name", ["square.csv", "square.json", "flip.yaml"])
def test_validate_documented_examples_pass(name: str, model: VehicleModel) -> None:
    issues = validate_trajectory(load_trajectory(EXAMPLES / name), model)
    assert issues == [], [str(i) for i in issues]


def test_validate_speed_violation_names_segment_and_limit(model: VehicleModel) -> None:
    traj = _move(1.5, (3.0, 0.0, 1.5))  # peak 1.875 * 3 / 1.5 = 3.75 m/s
    issues = [i for i in validate_trajectory(traj, model) if i.field == "velocity"]
    assert len(issues) == 1
    iss = issues[0]
    assert iss.index == 1  # the segment starting at keyframe 1
    assert iss.limit == "max_speed_m_s = 2"
    assert iss.t_s == pytest.approx(1.75, abs=0.01)  # peak at mid-move
    assert "3.75" in iss.message


def test_validate_acceleration_violation_is_reported(model: VehicleModel) -> None:
    traj = _move(2.0, (1.0, 0.0, 1.5))  # peak 5.77 * 1 / 4 = 1.44 m/s^2
    limits = TrajectoryLimits(max_acceleration_m_s2=1.0)
    issues = validate_trajectory(traj, model, limits)
    assert _fields(issues) == {"acceleration"}
    assert len(issues) == 2  # the accelerating and the braking phase
    assert all(i.limit == "max_acceleration_m_s2 = 1" for i in issues)


def test_validate_angular_rate_violation_is_reported(model: VehicleModel) -> None:
    traj = _rotate(1.0, (0.0, 0.0, 1.0), 90.0)  # yaw: peak 1.875 * pi/2 = 2.95 rad/s
    issues = validate_trajectory(traj, model, replace(LOOSE, max_angular_rate_rad_s=2.0))
    assert _fields(issues) == {"angular_velocity"}
    assert [i.index for i in issues] == [1, 2]


def test_validate_geofence_violation_names_axis(model: VehicleModel) -> None:
    traj = _move(6.0, (0.0, 0.0, 4.5))
    issues = validate_trajectory(traj, model)
    assert _fields(issues) == {"position"}
    assert "z = 4.500 m" in issues[0].message and issues[0].limit == "geofence z in [0.3, 4] m"
    assert issues[0].index == 2  # keyframe 2 and after: at 4.5 m


def test_validate_force_envelope_violation_is_reported(model: VehicleModel) -> None:
    # sideways, peak 5.77 * 3 / 0.64 = 27 m/s^2 (a vertical move this hard would need the
    # thrust reversed while braking, which the tilt-rate check reports too)
    traj = _move(0.8, (3.0, 0.0, 1.5))
    limits = replace(LOOSE, envelope_fraction=0.8)
    issues = validate_trajectory(traj, model, limits)
    assert _fields(issues) == {"force", "wrench"}  # the combined check agrees
    assert issues[0].index == 1 and "envelope" in (issues[0].limit or "")
    # the required force at the peak is really beyond 80 % of the vehicle's
    F = feed_forward_wrench(model, traj.sample_many([issues[0].t_s]))[0, :3]
    env = force_envelope_physical(model, (F / np.linalg.norm(F))[None, :], limit="limit")
    assert np.linalg.norm(F) > 0.8 * env[0]


def test_validate_torque_envelope_violation_is_reported(model: VehicleModel) -> None:
    traj = _rotate(0.12, (1.0, 0.0, 0.0), 60.0)  # roll: peak 5.77 * 1.05 / 0.12^2 = 420 rad/s^2
    limits = replace(LOOSE, envelope_fraction=0.8)
    issues = validate_trajectory(traj, model, limits)
    assert "torque" in _fields(issues) and "force" not in _fields(issues)
    # (the allocation would also have to swing arms round: tilt_rate may be reported too)
    iss = next(i for i in issues if i.field == "torque")
    tau = feed_forward_wrench(model, traj.sample_many([iss.t_s]))[0, 3:]
    env = torque_envelope_physical(model, (tau / np.linalg.norm(tau))[None, :], limit="limit")
    assert np.linalg.norm(tau) > 0.8 * env[0]


def test_validate_force_and_torque_together_beyond_envelope_is_reported(
    model: VehicleModel,
) -> None:
    # roll 60 deg in 0.2 s and back while hovering: force (weight) about 46 % and torque about
    # 58 % of their own envelopes, but together about 71 % of the wrench envelope
    traj = _rotate(0.2, (1.0, 0.0, 0.0), 60.0)
    issues = validate_trajectory(traj, model, replace(LOOSE, envelope_fraction=0.64))
    assert "wrench" in _fields(issues) and not {"force", "torque"} & _fields(issues)
    issues = [i for i in issues if i.field == "wrench"]  # (tilt_rate: arms swung round too)
    assert issues[0].limit == "0.64 x physical wrench envelope at the rotor limit"
    w = feed_forward_wrench(model, traj.sample_many([issues[0].t_s]))
    assert combined_wrench_usage(model, w)[0] > 0.64


def test_combined_wrench_usage_matches_single_envelopes_and_convexity(model: VehicleModel) -> None:
    up = np.array([[0.0, 0.0, 1.0]])
    roll = np.array([[1.0, 0.0, 0.0]])
    s_f = force_envelope_physical(model, up, limit="limit")[0]
    s_t = torque_envelope_physical(model, roll, limit="limit")[0]
    pure = combined_wrench_usage(
        model, np.array([[0, 0, 0.5 * s_f, 0, 0, 0], [0, 0, 0, 0.5 * s_t, 0, 0]])
    )
    np.testing.assert_allclose(pure, 0.5, rtol=1e-3)
    both = combined_wrench_usage(model, np.array([[0, 0, 0.4 * s_f, 0.4 * s_t, 0, 0]]))[0]
    assert 0.4 < both <= 0.8 + 1e-6  # at least each part, at most their sum (convex set with 0)


def test_validate_tilt_rate_violation_names_arm(model: VehicleModel) -> None:
    traj = _rotate(0.6, (1.0, 0.0, 0.0), 80.0)  # roll at up to 1.875 * 1.4 / 0.6 = 4.4 rad/s
    limits = replace(LOOSE, tilt_rate_fraction=0.9)
    issues = validate_trajectory(traj, model, limits)
    assert _fields(issues) == {"tilt_rate"}
    assert any("arm 1 " in i.message for i in issues)  # arm 1 lies along the roll axis x_b
    assert all(i.limit == "0.9 x tilt_rate_limit_rad_s = 3.6 rad/s" for i in issues)


def test_validate_caps_issues_per_kind(model: VehicleModel) -> None:
    n = 8
    t = np.arange(n + 1) * 1.0
    p = np.array([[3.0 * (k % 2), 0.0, 1.5] for k in range(n + 1)])  # 3 m in 1 s, back and forth
    traj = Trajectory(t, p, [IDENTITY] * (n + 1), np.zeros((n + 1, 3)), np.zeros((n + 1, 3)))
    limits = replace(LOOSE, max_speed_m_s=2.0, max_issues_per_kind=3)
    issues = validate_trajectory(traj, model, limits)
    speed = [i for i in issues if i.field == "velocity"]
    assert len(speed) == 4
    assert speed[-1].index is None and f"{n} in total" in speed[-1].message


def test_trajectory_limits_reject_nonsense() -> None:
    with pytest.raises(ValueError, match="max_speed_m_s"):
        TrajectoryLimits(max_speed_m_s=-1.0)
    with pytest.raises(ValueError, match="z_range_m"):
        TrajectoryLimits(z_range_m=(4.0, 0.3))


def test_validate_too_long_trajectory_is_reported_without_sampling(model: VehicleModel) -> None:
    t = [0.0, 5000.0]
    traj = Trajectory(t, [HOVER_POSITION_M] * 2, [IDENTITY] * 2)
    issues = validate_trajectory(traj, model)
    assert [(i.index, i.field, i.limit) for i in issues] == [(1, "t", "max_duration_s = 1200")]
