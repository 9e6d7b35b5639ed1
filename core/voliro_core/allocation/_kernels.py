"""Compiled (numba) per-step kernels of the allocators.

The allocation runs at the 250 Hz control rate inside a simulator that must reach 100x real
time, so one step is a single compiled call on preallocated arrays: the 24x6 product A^+ w,
six atan2, a few acos and the projection (the paper's case is exactly that this is cheap).
Index layout as in ``voliro_core.model``: rotor j = 0..11 on arm j % 6, u[2j] = sin(alpha) Omega_j,
u[2j+1] = cos(alpha) Omega_j.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from voliro_core.jit import njit as _njit

_F = TypeVar("_F", bound=Callable[..., Any])

_TWO_PI = 2.0 * math.pi
_HALF_PI = 0.5 * math.pi




@_njit
def _wrap(x: float) -> float:
    """Shortest signed angle in [-pi, pi)."""
    return x - _TWO_PI * math.floor((x + math.pi) / _TWO_PI)


# Layout of the packed configuration vector of paper_step (fewer arguments = cheaper dispatch).
CFG_RATE, CFG_OMEGA_MAX, CFG_HANDLED = 0, 1, 2
CFG_PHI_0, CFG_PHI_D, CFG_PHI_T, CFG_C_T, CFG_OMEGA_U = 3, 4, 5, 6, 7
CFG_COS_PHI_D, CFG_COS_PHI_T, CFG_SIN_PHI_T, CFG_CABLE = 8, 9, 10, 11
CFG_SIZE = 12
# Layout of paper_step's single output vector.
OUT_ALPHA, OUT_OMEGA, OUT_U, OUT_K_ALPHA, OUT_SIZE = 0, 6, 18, 42, 48


@_njit
def paper_step(
    pinv: np.ndarray,
    arm_axes: np.ndarray,
    bias: np.ndarray,
    cfg: np.ndarray,
    wrench: np.ndarray,
    alpha_prev: np.ndarray,
    alpha_meas: np.ndarray,
    project_measured: bool,
    dt_s: float,
    out: np.ndarray,
) -> float:
    """One step of the paper's allocation (NOTES.md "order of operations" 2-7).

    alpha_prev: the previous *commanded* tilt angles (the paper's alpha_prev): the damping,
    unwinding and rate limit step from them, so the commands ramp at exactly the rate limit
    whatever the servo's lag. With project_measured, each rotor's (sin, cos) pair is
    projected onto the measured angle alpha_meas, where the arm points while the speeds act;
    without, onto the new command (the paper's step 7, for an ideal servo).

    cfg: packed parameters (CFG_* indices, angles in rad); out (48,): alpha (6), Omega (12),
    u (24), k_alpha (6) at the OUT_* offsets. Returns k_t, or -1.0 if the wrench is not finite.
    With cfg[CFG_HANDLED] == 0 the singularity handling is skipped (PseudoInverseAllocator).
    """
    for c in range(6):
        if not math.isfinite(wrench[c]):
            return -1.0
    # 2. u = A^+ w (A^+ precomputed once: A is constant, rank 6).
    for r in range(24):
        acc = 0.0
        for c in range(6):
            acc += pinv[r, c] * wrench[c]
        out[OUT_U + r] = acc
    fx = wrench[0]
    fy = wrench[1]
    fz = wrench[2]
    f_norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    directional = cfg[CFG_HANDLED] != 0.0 and f_norm > 0.0
    phi_0 = cfg[CFG_PHI_0]
    phi_d = cfg[CFG_PHI_D]
    # 5. rank-loss multiplier: phi = angle to the nearer of the z_b-axis and the z_b-plane.
    # acos only inside the threshold cone/band (cosine comparisons first: cheaper).
    k_t = 0.0
    phi_t = cfg[CFG_PHI_T]
    if directional and phi_t > 0.0:
        cz = min(1.0, abs(fz) / f_norm)
        if cz > cfg[CFG_COS_PHI_T] or cz < cfg[CFG_SIN_PHI_T]:
            theta = math.acos(cz)
            phi = min(theta, _HALF_PI - theta)
            if phi < phi_t:
                k_t = (1.0 - phi / phi_t) ** 2
    bias_rad = k_t * cfg[CFG_C_T]
    # sin/cos of the bias, once per step (it is +-bias_rad on every arm).
    sin_bias = math.sin(bias_rad) if bias_rad != 0.0 else 0.0
    cos_bias = math.cos(bias_rad) if bias_rad != 0.0 else 1.0
    unwind_max = cfg[CFG_OMEGA_U] * dt_s
    max_step = cfg[CFG_RATE] * dt_s
    omega_sq_max = cfg[CFG_OMEGA_MAX]
    cos_phi_d = cfg[CFG_COS_PHI_D]
    for i in range(6):
        up = i
        lo = i + 6
        # 3. "each pair of rows is summed", then atan2; the k_t bias is part of the target
        # (see SingularityHandlingAllocator for why it is added before the damping).
        s_sum = out[OUT_U + 2 * up] + out[OUT_U + 2 * lo]
        c_sum = out[OUT_U + 2 * up + 1] + out[OUT_U + 2 * lo + 1]
        target = math.atan2(s_sum, c_sum) + bias[i] * bias_rad
        a_prev = alpha_prev[i]
        d = _wrap(target - a_prev)
        # The shortest way would wind the cable past its end: go the other way round.
        if abs(a_prev + d) > cfg[CFG_CABLE]:
            d -= math.copysign(_TWO_PI, d)
        # 4. arm-axis damping and cable unwinding toward 0.
        k_a = 0.0
        if directional:
            cos_eta = abs(fx * arm_axes[i, 0] + fy * arm_axes[i, 1] + fz * arm_axes[i, 2]) / f_norm
            if cos_eta > cos_phi_d:
                eta = math.acos(min(1.0, cos_eta))
                if eta <= phi_0:
                    k_a = 1.0
                elif eta < phi_d:
                    k_a = (1.0 - (eta - phi_0) / (phi_d - phi_0)) ** 2
                d = d * (1.0 - k_a)
                # Unwind by at most |alpha_prev| so the arm stops at 0 instead of chattering.
                unwind = min(k_a * unwind_max, abs(a_prev))
                if a_prev > 0.0:
                    d -= unwind
                elif a_prev < 0.0:
                    d += unwind
        # 6. tilt-rate limit.
        reached = k_a == 0.0 and -max_step <= d <= max_step
        if d > max_step:
            d = max_step
        elif d < -max_step:
            d = -max_step
        a = a_prev + d
        out[OUT_ALPHA + i] = a
        out[OUT_K_ALPHA + i] = k_a
        # 7. project each rotor's (sin, cos) pair onto the measured (or the new) tilt angle.
        # When that is the target reached this step (the common case), sin/cos of it are
        # the normalised summed pair rotated by the bias: no trigonometric calls.
        r_sum = math.sqrt(s_sum * s_sum + c_sum * c_sum)
        a_proj = alpha_meas[i] if project_measured else a
        if reached and a_proj == a and r_sum > 0.0:
            sb = bias[i] * sin_bias
            sa = (s_sum * cos_bias + c_sum * sb) / r_sum
            ca = (c_sum * cos_bias - s_sum * sb) / r_sum
        else:
            sa = math.sin(a_proj)
            ca = math.cos(a_proj)
        for j in (up, lo):
            om = sa * out[OUT_U + 2 * j] + ca * out[OUT_U + 2 * j + 1]
            if om < 0.0:
                om = 0.0  # would need an inverted propeller
            elif om > omega_sq_max:
                om = omega_sq_max
            out[OUT_OMEGA + j] = om
    return k_t


DLS_RATE, DLS_OMEGA_MAX, DLS_OMEGA_SCALE, DLS_DAMPING_SQ, DLS_CFG_SIZE = 0, 1, 2, 3, 4
DLS_OUT_SIZE = 42  # alpha (6), Omega (12), u (24) at OUT_ALPHA, OUT_OMEGA, OUT_U


@_njit
def dls_step(
    A: np.ndarray,
    cfg: np.ndarray,
    wrench: np.ndarray,
    alpha_prev: np.ndarray,
    omega_prev: np.ndarray,
    dt_s: float,
    jac: np.ndarray,
    gram: np.ndarray,
    err: np.ndarray,
    out: np.ndarray,
) -> bool:
    """One damped-least-squares (Wampler 1986) step on the paper's eq. (d_fb).

    Variables q = [Omega / omega_scale (12), alpha (6)], Jacobian
    J = [A_alpha(alpha) omega_scale, sum_j d a_j/d alpha Omega_j] (6x18), and
    dq = J^T (J J^T + lambda^2 I)^-1 (w_d - A_alpha(alpha) Omega): a 6x6 solve every step,
    the cost the paper avoids. Returns False for a non-finite wrench.
    """
    rate_limit_rad_s = cfg[DLS_RATE]
    omega_sq_max = cfg[DLS_OMEGA_MAX]
    omega_scale = cfg[DLS_OMEGA_SCALE]
    damping_sq = cfg[DLS_DAMPING_SQ]
    for c in range(6):
        if not math.isfinite(wrench[c]):
            return False
        err[c] = wrench[c]
    for r in range(6):
        for c in range(18):
            jac[r, c] = 0.0
    for j in range(12):
        i = j % 6
        sa = math.sin(alpha_prev[i])
        ca = math.cos(alpha_prev[i])
        om = omega_prev[j]
        for r in range(6):
            a_s = A[r, 2 * j]
            a_c = A[r, 2 * j + 1]
            col = sa * a_s + ca * a_c
            jac[r, j] = col * omega_scale
            jac[r, 12 + i] += (ca * a_s - sa * a_c) * om
            err[r] -= col * om
    # gram = J J^T + lambda^2 I, then an in-place Cholesky factorisation.
    for r in range(6):
        for c in range(r + 1):
            acc = 0.0
            for k in range(18):
                acc += jac[r, k] * jac[c, k]
            gram[r, c] = acc
        gram[r, r] += damping_sq
    for c in range(6):
        acc = gram[c, c]
        for k in range(c):
            acc -= gram[c, k] * gram[c, k]
        diag = math.sqrt(acc)
        gram[c, c] = diag
        for r in range(c + 1, 6):
            acc = gram[r, c]
            for k in range(c):
                acc -= gram[r, k] * gram[c, k]
            gram[r, c] = acc / diag
    # Solve L L^T y = err in place of err.
    for r in range(6):
        acc = err[r]
        for k in range(r):
            acc -= gram[r, k] * err[k]
        err[r] = acc / gram[r, r]
    for r in range(5, -1, -1):
        acc = err[r]
        for k in range(r + 1, 6):
            acc -= gram[k, r] * err[k]
        err[r] = acc / gram[r, r]
    max_step = rate_limit_rad_s * dt_s
    for i in range(6):
        d = 0.0
        for r in range(6):
            d += jac[r, 12 + i] * err[r]
        if d > max_step:
            d = max_step
        elif d < -max_step:
            d = -max_step
        out[OUT_ALPHA + i] = alpha_prev[i] + d
    for j in range(12):
        d = 0.0
        for r in range(6):
            d += jac[r, j] * err[r]
        om = omega_prev[j] + omega_scale * d
        if om < 0.0:
            om = 0.0
        elif om > omega_sq_max:
            om = omega_sq_max
        out[OUT_OMEGA + j] = om
        a = out[OUT_ALPHA + j % 6]
        out[OUT_U + 2 * j] = math.sin(a) * om
        out[OUT_U + 2 * j + 1] = math.cos(a) * om
    return True
