"""The paper's singularity multipliers k_t and k_alpha, vectorised (numpy).

These are the reference formulas; the per-step numba kernel in ``_kernels.py`` inlines the same
arithmetic and the tests check both against each other.

Rank loss (paper, eq. for k_t): phi is the angle between F_d and the nearer of the z_b-axis
and the z_b-plane (NOTES.md note 6); k_t = (1 - phi/phi_t)^2 for phi < phi_t, else 0.
Arm axis (paper, eq. for k_alpha): eta_i is the angle between F_d and the line of arm i;
k_alpha = 1 for eta <= phi_0, (1 - (eta - phi_0)/(phi_d - phi_0))^2 between, 0 above phi_d.
Bias directions b_i = (-1)^i for the paper's 1-based arms i = 1..6, i.e. for the 0-based arm
index k = i - 1 used in code, b_k = (-1)^(k+1) = [-1, +1, -1, +1, -1, +1].
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: b_k for 0-based arms k = 0..5 (paper's b_i = (-1)^i with i = k + 1).
TILT_BIAS_SIGNS: FloatArray = np.array([(-1.0) ** (k + 1) for k in range(6)])


def k_t_multiplier(phi_rad: ArrayLike, phi_t_rad: float) -> FloatArray:
    """Rank-loss tilt-bias multiplier k_t(phi) (paper, quadratic below phi_t)."""
    phi = np.asarray(phi_rad, dtype=np.float64)
    if phi_t_rad <= 0.0:
        return np.zeros_like(phi)
    return np.where(phi < phi_t_rad, (1.0 - phi / phi_t_rad) ** 2, 0.0)


def k_alpha_multiplier(eta_rad: ArrayLike, phi_0_rad: float, phi_d_rad: float) -> FloatArray:
    """Arm-axis damping multiplier k_alpha(eta) (paper: 1 below phi_0, quadratic to phi_d)."""
    eta = np.asarray(eta_rad, dtype=np.float64)
    ramp = (1.0 - (eta - phi_0_rad) / (phi_d_rad - phi_0_rad)) ** 2
    return np.where(eta <= phi_0_rad, 1.0, np.where(eta < phi_d_rad, ramp, 0.0))


def rank_loss_angle_rad(force: ArrayLike) -> FloatArray:
    """phi: angle of F (..., 3) to the nearer of the z_b-axis and the z_b-plane, in [0, pi/4].

    Zero forces get pi/4 (no direction, hence no bias)."""
    f = np.asarray(force, dtype=np.float64)
    norm = np.linalg.norm(f, axis=-1)
    safe = np.where(norm > 0.0, norm, 1.0)
    theta = np.arccos(np.clip(np.abs(f[..., 2]) / safe, 0.0, 1.0))  # to the z_b-axis line
    phi = np.minimum(theta, 0.5 * math.pi - theta)
    return np.where(norm > 0.0, phi, 0.25 * math.pi)


def arm_axis_angles_rad(force: ArrayLike, arm_axes: ArrayLike) -> FloatArray:
    """eta (..., 6): angle of F (..., 3) to the line of each arm axis (6, 3), in [0, pi/2].

    Zero forces get pi/2 (no direction, hence no damping)."""
    f = np.asarray(force, dtype=np.float64)
    norm = np.linalg.norm(f, axis=-1)[..., None]
    safe = np.where(norm > 0.0, norm, 1.0)
    cos_eta = np.abs(f @ np.asarray(arm_axes, dtype=np.float64).T) / safe
    eta = np.arccos(np.clip(cos_eta, 0.0, 1.0))
    return np.where(norm > 0.0, eta, 0.5 * math.pi)


def wrap_angle_rad(x: ArrayLike) -> FloatArray:
    """Shortest signed angle in [-pi, pi)."""
    a = np.asarray(x, dtype=np.float64)
    return (a + math.pi) % (2.0 * math.pi) - math.pi
