"""The paper's allocator (with singularity handling) and the plain pseudo-inverse baseline.

One step, as NOTES.md "order of operations" lists it (steps 2-7; step 1 is the controller):
    2. u = A^+ [F_d, tau_d], A^+ precomputed once (A is constant and of rank 6);
    3. per arm, alpha_target = atan2(u_sin_up + u_sin_lo, u_cos_up + u_cos_lo) + k_t b_i c_t,
       delta = shortest signed angle from alpha_prev (alpha itself stays continuous, note 7),
       or the other way round if the shortest would wind the cable past tilt.cable_limit_deg;
    4. delta' = delta (1 - k_alpha,i), delta* = delta' - sign(alpha_prev) k_alpha,i omega_u dt;
    5. k_t from the angle phi of F_d to the z_b-axis / z_b-plane (rank loss);
    6. alpha = alpha_prev + sign(delta*) min(|delta*|, alpha_dot_max dt);
    7. Omega_j = sin(alpha) u_sin_j + cos(alpha) u_cos_j, negative -> 0, clamped at the limit;
       with a measured angle given, Omega is projected onto it instead (``allocate``).

Deviation from a literal reading of the paper, on purpose: the paper writes the bias as
delta~ = delta + k_t b_i c_t and NOTES.md adds it after the damping. Added to a *step*, the bias
re-applies every step; for an arm frozen by k_alpha = 1 (force along the arm axis, which lies in
the z_b-plane where k_t = 1) that would turn the arm continuously at the rate limit. Adding the
bias to the tilt *target* instead gives the paper's steady state alpha = atan2(...) + k_t b_i c_t
and lets k_alpha freeze the arm as intended. The unwinding step is capped at |alpha_prev| so an
unwound arm rests at 0 instead of chattering around it.
"""

from __future__ import annotations

import math

import numpy as np

from voliro_core.allocation import _kernels as kern
from voliro_core.allocation._kernels import paper_step
from voliro_core.allocation.result import (
    AllocationResult,
    FloatArray,
    PackedLimit,
    checked_omega_sq_max,
    checked_step,
    checked_tilt_rate_limit,
    wrench_not_finite,
)
from voliro_core.allocation.singularity import TILT_BIAS_SIGNS
from voliro_core.model import VehicleModel
from voliro_core.model.params import SingularityParams


class _ProjectionAllocator:
    """Shared machinery of the paper's steps; ``_handled`` switches singularity handling.

    ``tilt_rate_limit_rad_s``, ``omega_sq_max`` and ``singularity`` are reassignable at run time
    (PARAM changes in flight); each assignment refreshes the kernel's packed parameters.
    """

    _handled: bool = False

    def __init__(self, model: VehicleModel, singularity: SingularityParams | None = None) -> None:
        self.model = model
        self._pinv: FloatArray = np.ascontiguousarray(model.allocation_pinv())
        self._arm_axes: FloatArray = np.ascontiguousarray(model.arm_axes)
        self._bias: FloatArray = TILT_BIAS_SIGNS.copy()
        self._cfg: FloatArray = np.zeros(kern.CFG_SIZE)
        self._cfg[kern.CFG_HANDLED] = 1.0 if self._handled else 0.0
        # The cable-winding limit (vehicle TOML tilt.cable_limit_deg): targets are reached
        # the other way round rather than past it.
        self._cfg[kern.CFG_CABLE] = math.radians(model.params.tilt.cable_limit_deg)
        self.tilt_rate_limit_rad_s = model.tilt_rate_limit_rad_s
        self.omega_sq_max = model.omega_sq_limit
        self.singularity = singularity if singularity is not None else model.params.singularity

    tilt_rate_limit_rad_s = PackedLimit(
        kern.CFG_RATE, checked_tilt_rate_limit, "alpha_dot_max (rad/s) of step 6."
    )
    omega_sq_max = PackedLimit(
        kern.CFG_OMEGA_MAX, checked_omega_sq_max,
        "Rotor clamp of step 7, Omega = omega^2 in (rad/s)^2.",
    )

    @property
    def singularity(self) -> SingularityParams:
        """Singularity-handling parameters (the paper's table)."""
        return self._singularity

    @singularity.setter
    def singularity(self, value: SingularityParams) -> None:
        if not value.phi_0_deg < value.phi_d_deg:
            raise ValueError("singularity.phi_0_deg must be below singularity.phi_d_deg")
        self._singularity = value
        cfg = self._cfg
        # Radians and threshold cosines once here, not every step.
        cfg[kern.CFG_PHI_0] = math.radians(value.phi_0_deg)
        cfg[kern.CFG_PHI_D] = math.radians(value.phi_d_deg)
        cfg[kern.CFG_PHI_T] = math.radians(value.phi_t_deg)
        cfg[kern.CFG_C_T] = math.radians(value.c_t_deg)
        cfg[kern.CFG_OMEGA_U] = value.omega_u_rad_s
        cfg[kern.CFG_COS_PHI_D] = math.cos(math.radians(value.phi_d_deg))
        cfg[kern.CFG_COS_PHI_T] = math.cos(math.radians(value.phi_t_deg))
        cfg[kern.CFG_SIN_PHI_T] = math.sin(math.radians(value.phi_t_deg))

    def kernel_arrays(self) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """(A^+, arm axes, bias signs, packed parameters): the arrays ``_kernels.paper_step``
        takes, for callers that fuse the step into their own compiled loop. The parameter array
        is live: later assignments to the reassignable attributes update it in place."""
        return self._pinv, self._arm_axes, self._bias, self._cfg

    def allocate(
        self, wrench_d: FloatArray, alpha_prev: FloatArray, dt_s: float,
        alpha_meas: FloatArray | None = None,
    ) -> AllocationResult:
        """One allocation step from the desired body wrench [F_d, tau_d] (6,).

        alpha_prev: (6,) the previous commanded (continuous) tilt angles, from which the rate
        limit steps; dt_s: step length. alpha_meas: (6,) the measured angles the rotor speeds
        are projected onto; None projects onto the new command (the paper's ideal servo).
        Raises ValueError for a non-finite wrench, wrong shapes or a non-positive dt_s.
        """
        w, a_prev, a_meas = checked_step(wrench_d, alpha_prev, dt_s, alpha_meas)
        out = np.empty(kern.OUT_SIZE)
        k_t = paper_step(self._pinv, self._arm_axes, self._bias, self._cfg, w, a_prev, a_meas,
                         alpha_meas is not None, dt_s, out)
        if k_t < 0.0:
            raise wrench_not_finite(w)
        return AllocationResult(
            out[kern.OUT_ALPHA : kern.OUT_OMEGA],
            out[kern.OUT_OMEGA : kern.OUT_U],
            out[kern.OUT_U : kern.OUT_K_ALPHA],
            float(k_t),
            out[kern.OUT_K_ALPHA : kern.OUT_SIZE],
        )


class SingularityHandlingAllocator(_ProjectionAllocator):
    """The paper's allocator: A^+ projection with k_t tilt bias, k_alpha damping and unwinding."""

    _handled = True


class PseudoInverseAllocator(_ProjectionAllocator):
    """The paper's steps without singularity handling (k_t = 0, k_alpha = 0 always)."""

    _handled = False

    def __init__(self, model: VehicleModel) -> None:
        super().__init__(model)
