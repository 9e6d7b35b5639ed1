"""Steady-state allocation of many wrenches at once (numpy, vectorised), for analysis.

For a constant desired wrench the paper's allocator settles, once the tilt-rate limit no longer
binds, at alpha = atan2(summed pairs) + k_t b_i c_t and Omega = the projection of u onto that
alpha (steps 2, 3, 5, 7). The arm-axis damping k_alpha only slows or freezes the approach
(its steady state depends on the history and on dt), so it does not enter the static maps.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from voliro_core.allocation.result import FloatArray
from voliro_core.allocation.singularity import (
    TILT_BIAS_SIGNS,
    k_t_multiplier,
    rank_loss_angle_rad,
)
from voliro_core.model import ARM_OF_ROTOR, N_ARMS, VehicleModel
from voliro_core.model.params import SingularityParams


@dataclass(frozen=True)
class SteadyAllocation:
    """Steady-state commands for N wrenches: alpha (N,6), omega_sq (N,12), u (N,24), k_t (N,)."""

    alpha_rad: FloatArray
    omega_sq: FloatArray
    u: FloatArray
    k_t: FloatArray


def allocate_steady(
    model: VehicleModel,
    wrenches: ArrayLike,
    singularity: SingularityParams | None = None,
    omega_sq_max: float | None = None,
) -> SteadyAllocation:
    """Steady-state allocation of wrenches (N, 6); ``singularity`` None = plain pseudo-inverse.

    Omega is clipped at 0 (no inverted thrust) and, if ``omega_sq_max`` is given, at that limit.
    """
    W = np.atleast_2d(np.asarray(wrenches, dtype=np.float64))
    if W.shape[-1] != 6 or W.ndim != 2:
        raise ValueError(f"wrenches must have shape (N, 6), got {W.shape}")
    u = W @ model.allocation_pinv().T  # (N, 24)
    u_sin = u[:, 0::2]
    u_cos = u[:, 1::2]
    alpha = np.arctan2(u_sin[:, :N_ARMS] + u_sin[:, N_ARMS:], u_cos[:, :N_ARMS] + u_cos[:, N_ARMS:])
    if singularity is not None:
        k_t = k_t_multiplier(rank_loss_angle_rad(W[:, :3]), math.radians(singularity.phi_t_deg))
        alpha = alpha + k_t[:, None] * TILT_BIAS_SIGNS * math.radians(singularity.c_t_deg)
    else:
        k_t = np.zeros(W.shape[0])
    a = alpha[:, ARM_OF_ROTOR]
    omega_sq = np.maximum(np.sin(a) * u_sin + np.cos(a) * u_cos, 0.0)
    if omega_sq_max is not None:
        omega_sq = np.minimum(omega_sq, omega_sq_max)
    return SteadyAllocation(alpha, omega_sq, u, k_t)


def effectiveness_batch(model: VehicleModel, alpha: ArrayLike) -> FloatArray:
    """A_alpha for many tilt-angle sets: alpha (N, 6) -> (N, 6, 12)."""
    a = np.asarray(alpha, dtype=np.float64)[:, ARM_OF_ROTOR]  # (N, 12)
    A = model.allocation_matrix()
    return np.sin(a)[:, None, :] * A[None, :, 0::2] + np.cos(a)[:, None, :] * A[None, :, 1::2]
