"""so3: the one attitude error (scalar and row-wise) and Euler angles (scalar and row-wise)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.so3 import (
    quat_angle_rad,
    quat_angle_rad_array,
    quat_from_axis_angle,
    quat_from_euler_zyx,
    quat_mul,
    quat_to_euler_zyx,
    quat_to_euler_zyx_array,
    quat_to_rot,
    rotation_angle_rad,
)

RNG_SEED = 7
N_PAIRS = 500


def _random_quats(rng: np.random.Generator, n: int) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def test_quat_angle_scalar_array_and_rotation_matrices_agree() -> None:
    rng = np.random.default_rng(RNG_SEED)
    a, b = _random_quats(rng, N_PAIRS), _random_quats(rng, N_PAIRS)
    batch = quat_angle_rad_array(a, b)
    scalar = np.array([quat_angle_rad(qa, qb) for qa, qb in zip(a, b, strict=True)])
    from_rot = np.array(
        [rotation_angle_rad(quat_to_rot(qa), quat_to_rot(qb)) for qa, qb in zip(a, b, strict=True)]
    )
    np.testing.assert_allclose(scalar, batch, rtol=0.0, atol=1e-12)
    # acos of the trace loses digits near 0 and pi: compare at 1e-7 rad.
    np.testing.assert_allclose(batch, from_rot, rtol=0.0, atol=1e-7)
    assert np.all((batch >= 0.0) & (batch <= math.pi + 1e-12))


@pytest.mark.parametrize("angle_deg", [0.0, 1e-4, 0.5, 30.0, 90.0, 179.0, 180.0])
def test_quat_angle_of_known_rotation_either_sign(angle_deg: float) -> None:
    q0 = quat_from_axis_angle([0.3, -0.5, 0.8], 0.7)
    dq = quat_from_axis_angle([1.0, 2.0, -0.5], math.radians(angle_deg))
    q1 = quat_mul(q0, dq)
    want = math.radians(angle_deg)
    assert quat_angle_rad(q0, q1) == pytest.approx(want, abs=1e-12)
    assert quat_angle_rad(q0, -q1) == pytest.approx(want, abs=1e-12)  # q and -q: one attitude
    got = quat_angle_rad_array(np.stack([q0, q0]), np.stack([q1, -q1]))
    np.testing.assert_allclose(got, [want, want], rtol=0.0, atol=1e-12)


def test_quat_angle_small_angle_keeps_precision_of_float32_quaternions() -> None:
    """The chord form resolves a 0.001 deg error from float32 (MAVLink) quaternions, where
    2 acos(a . b) rounds the dot product to 1 and reads a different angle."""
    q0 = quat_from_axis_angle([0.0, 0.0, 1.0], 0.3)
    q1 = quat_mul(q0, quat_from_axis_angle([1.0, 0.0, 0.0], math.radians(1e-3)))
    a, b = q0.astype(np.float32).astype(np.float64), q1.astype(np.float32).astype(np.float64)
    assert math.degrees(quat_angle_rad(a, b)) == pytest.approx(1e-3, rel=0.1)
    acos_form = math.degrees(2.0 * math.acos(min(1.0, abs(float(a @ b)))))
    assert acos_form != pytest.approx(1e-3, rel=0.1)


def test_quat_angle_normalises_and_array_marks_missing_rows() -> None:
    q = quat_from_axis_angle([0.0, 1.0, 0.0], 0.4)
    assert quat_angle_rad(2.0 * q, [0.5, 0.0, 0.0, 0.0]) == pytest.approx(0.4, abs=1e-12)
    got = quat_angle_rad_array(
        np.array([q, [np.nan, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [np.inf, 0.0, 0.0, 0.0]]),
        np.array([[1.0, 0.0, 0.0, 0.0]] * 4),
    )
    assert got[0] == pytest.approx(0.4, abs=1e-12)
    assert np.isnan(got[1:]).all()
    assert quat_angle_rad_array(np.zeros((0, 4)), np.zeros((0, 4))).shape == (0,)
    for bad in ([0.0, 0.0, 0.0, 0.0], [np.nan, 0.0, 0.0, 1.0], [np.inf, 0.0, 0.0, 0.0]):
        assert math.isnan(quat_angle_rad(bad, q)) and math.isnan(quat_angle_rad(q, bad))


def test_quat_to_euler_array_matches_scalar() -> None:
    rng = np.random.default_rng(RNG_SEED)
    q = _random_quats(rng, N_PAIRS)
    batch = quat_to_euler_zyx_array(q)
    scalar = np.array([quat_to_euler_zyx(row) for row in q])
    assert batch.shape == (N_PAIRS, 3)
    np.testing.assert_allclose(batch, scalar, rtol=0.0, atol=1e-12)


def test_quat_from_euler_inverts_quat_to_euler() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for roll, pitch, yaw in rng.uniform([-3.1, -1.5, -3.1], [3.1, 1.5, 3.1], size=(100, 3)):
        q = quat_from_euler_zyx(roll, pitch, yaw)
        assert np.linalg.norm(q) == pytest.approx(1.0)
        np.testing.assert_allclose(quat_to_euler_zyx(q), (roll, pitch, yaw), atol=1e-9)
        # R = Rz(yaw) Ry(pitch) Rx(roll)
        cr, sr, cp, sp, cy, sy = (
            math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
            math.cos(yaw), math.sin(yaw),
        )  # fmt: skip
        rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
        ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
        rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
        np.testing.assert_allclose(quat_to_rot(q), rz @ ry @ rx, atol=1e-12)
