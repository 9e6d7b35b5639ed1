"""Damped least squares (Wampler 1986) allocation, the comparison the paper argues against.

The paper motivates its k_alpha scheme against "the damped pseudo-inverse of the allocation
matrix" applied at the derivative level of eq. (d_fb), where the tilt velocities appear:
[dF; dtau] = [A_alpha(alpha), sum_j d a_j/d alpha Omega_j] [dOmega; dalpha]. Damping the
constant A alone would change nothing worth damping (A has condition number ~4 and its damped
inverse could be precomputed), so this allocator does what the paper describes: every step it
builds the 6x18 Jacobian J at the previous tilt angles and rotor speeds and takes the damped
step dq = J^T (J J^T + lambda^2 I)^-1 (w_d - A_alpha(alpha_prev) Omega_prev), then applies the
same tilt-rate limit, non-negative Omega and rotor clamp as the paper's allocator.

Damping choice: Omega is scaled by the rotor limit (q = [Omega / Omega_lim, alpha]) so both
blocks of J are in newtons per unit; lambda = dls_damping_fraction * sigma_min(A) * Omega_lim,
i.e. the config's fraction of A's smallest singular value (in A's units) carried to that
scale. With the default 2 % the damped step differs from the undamped one by under 0.04 % where
J is well conditioned and the gain is bounded by 1 / (2 lambda) near singularities.

It is stateful (Omega_prev); the first step, or one after ``reset()``, starts from the plain
projection of A^+ w onto alpha_prev.
"""

from __future__ import annotations

import math

import numpy as np

from voliro_core.allocation import _kernels as kern
from voliro_core.allocation._kernels import dls_step
from voliro_core.allocation.pseudo_inverse import PseudoInverseAllocator
from voliro_core.allocation.result import (
    AllocationResult,
    FloatArray,
    PackedLimit,
    checked_omega_sq_max,
    checked_step,
    checked_tilt_rate_limit,
    wrench_not_finite,
)
from voliro_core.model import N_ARMS, N_ROTORS, VehicleModel


class DampedLeastSquaresAllocator:
    """Wampler's damped least squares on the derivative-level allocation of eq. (d_fb)."""

    def __init__(self, model: VehicleModel, damping_fraction: float | None = None) -> None:
        self.model = model
        self._A: FloatArray = np.ascontiguousarray(model.allocation_matrix())
        self._sigma_min = float(np.linalg.svd(self._A, compute_uv=False)[-1])
        self._cfg: FloatArray = np.zeros(kern.DLS_CFG_SIZE)
        self._cfg[kern.DLS_OMEGA_SCALE] = model.omega_sq_limit
        self.tilt_rate_limit_rad_s = model.tilt_rate_limit_rad_s
        self.omega_sq_max = model.omega_sq_limit
        self.damping_fraction = (
            model.params.allocation.dls_damping_fraction
            if damping_fraction is None
            else damping_fraction
        )
        self._jac = np.zeros((6, N_ARMS + N_ROTORS))
        self._gram = np.zeros((6, 6))
        self._err = np.zeros(6)
        self._omega_prev: FloatArray | None = None
        # The starting point (first step, after reset) is the plain projection.
        self._plain = PseudoInverseAllocator(model)

    tilt_rate_limit_rad_s = PackedLimit(
        kern.DLS_RATE, checked_tilt_rate_limit, "alpha_dot_max (rad/s) of the tilt step."
    )
    omega_sq_max = PackedLimit(
        kern.DLS_OMEGA_MAX, checked_omega_sq_max, "Rotor clamp, Omega = omega^2 in (rad/s)^2."
    )

    @property
    def damping_fraction(self) -> float:
        """lambda as a fraction of sigma_min(A) (module docstring); reassignable."""
        return self._damping_fraction

    @damping_fraction.setter
    def damping_fraction(self, value: float) -> None:
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"damping_fraction must be finite and >= 0, got {value!r}")
        self._damping_fraction = float(value)
        lam = self.damping_n
        # A tiny floor keeps the Cholesky factorisation defined if J loses rank (all Omega = 0).
        self._cfg[kern.DLS_DAMPING_SQ] = max(lam * lam, 1e-12)

    @property
    def damping_n(self) -> float:
        """lambda on the Omega/Omega_lim-scaled Jacobian, in newtons."""
        return self._damping_fraction * self._sigma_min * float(self._cfg[kern.DLS_OMEGA_SCALE])

    def kernel_arrays(self) -> tuple[FloatArray, FloatArray]:
        """(A, packed parameters): the arrays ``_kernels.dls_step`` takes, for callers that
        fuse the step into their own compiled loop (the parameter array is live)."""
        return self._A, self._cfg

    def reset(self) -> None:
        """Forget the previous rotor speeds (next step starts from the A^+ projection)."""
        self._omega_prev = None

    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float
    ) -> AllocationResult:
        """One damped step toward wrench_d (6,) from alpha_prev (6,) and the last Omega."""
        w, a_prev, _ = checked_step(wrench_d, alpha_prev, dt_s)
        if self._omega_prev is None:
            self._plain.omega_sq_max = self.omega_sq_max
            self._plain.tilt_rate_limit_rad_s = 0.0  # project onto alpha_prev itself
            self._omega_prev = np.array(self._plain.allocate(w, a_prev, dt_s).omega_sq)
        out = np.empty(kern.DLS_OUT_SIZE)
        ok = dls_step(
            self._A, self._cfg, w, a_prev, self._omega_prev, dt_s, self._jac, self._gram,
            self._err, out,
        )  # fmt: skip
        if not ok:
            raise wrench_not_finite(w)
        omega_sq = out[kern.OUT_OMEGA : kern.OUT_U]
        self._omega_prev = omega_sq
        return AllocationResult(
            out[kern.OUT_ALPHA : kern.OUT_OMEGA], omega_sq, out[kern.OUT_U :], 0.0, np.zeros(N_ARMS)
        )
