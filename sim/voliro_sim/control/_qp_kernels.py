"""Compiled (numba) per-step arithmetic of the QP allocator around the solver call.

The QP allocator's own numpy code (some 25 small-array operations a step) cost more than the
solver itself, so the two pieces around the solve are scalar loops here: ``fill`` writes stage
0's problem data (the linearised wrench rows, the rate cone and the bounds) into the
preallocated buffers, ``commands`` turns the solution into tilt and rotor commands. Layouts as
``qp_allocation``: z = [r (12), t (12)] / Omega_max; rotor j on arm j % 6; u[2j] = sin
component, u[2j+1] = cos component. The same source runs uncompiled (``.py_func``): tests
compare both.
"""

from __future__ import annotations

import math

import numpy as np
from voliro_core.jit import njit

_TWO_PI = 2.0 * math.pi


@njit
def fill(A: np.ndarray, a0: np.ndarray, w: np.ndarray, omega_max: float, step: float,
         cable: float, A0: np.ndarray, bu0: np.ndarray, bl0: np.ndarray, bu1: np.ndarray,
         bu2: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """Stage 0's rows and bounds for tilt a0 and wrench w; the tilt window into lo, hi (rad).

    A0 rows 0-5: Omega_max [A_alpha(a0), dA_alpha/dalpha(a0)]; rows 6-17 (r column): -tan(hi),
    rows 18-29: -tan(lo) (their t columns are fixed ones). Bounds: r_max = cos(widest side) for
    the 12 simple bounds of every stage; w for stage 0's equality rows."""
    for i in range(6):
        low = max(-step, -cable - a0[i])
        lo[i] = low
        hi[i] = max(min(step, cable - a0[i]), low)  # an arm past the cable's end stays
    for j in range(12):
        i = j % 6
        s = math.sin(a0[i])
        c = math.cos(a0[i])
        for r in range(6):
            a_s = A[r, 2 * j]
            a_c = A[r, 2 * j + 1]
            A0[r, j] = (s * a_s + c * a_c) * omega_max
            A0[r, 12 + j] = (c * a_s - s * a_c) * omega_max
        A0[6 + j, j] = -math.tan(hi[i])
        A0[18 + j, j] = -math.tan(lo[i])
        r_max = math.cos(max(-lo[i], hi[i]))
        bu0[j] = r_max
        bu1[j] = r_max
        bu2[j] = r_max
    for r in range(6):
        bu0[12 + r] = w[r]
        bl0[12 + r] = w[r]


@njit
def commands(z: np.ndarray, w: np.ndarray, a0: np.ndarray, a_meas: np.ndarray,
             project_new: bool, lo: np.ndarray, hi: np.ndarray, pinv: np.ndarray, cable: float,
             omega_max: float, idle: float, alpha: np.ndarray, omega_sq: np.ndarray,
             u: np.ndarray) -> None:
    """Tilt commands (the pair sum's angle step, in [lo, hi]; idle arms toward A^+ w's target),
    u (24) and Omega (12) projected onto the new (project_new) or the measured angles."""
    for i in range(6):
        r_sum = z[i] + z[i + 6]
        if r_sum < idle:
            # Idle arm: toward the angle of A^+ w's pair sum (qp_allocation's docstring).
            ss = 0.0
            cc = 0.0
            for k in (i, i + 6):
                for c in range(6):
                    ss += pinv[2 * k, c] * w[c]
                    cc += pinv[2 * k + 1, c] * w[c]
            x = math.atan2(ss, cc) - a0[i] + math.pi
            d = x - _TWO_PI * math.floor(x / _TWO_PI) - math.pi
            if abs(a0[i] + d) > cable:
                d -= math.copysign(_TWO_PI, d)
        else:
            d = math.atan2(z[12 + i] + z[18 + i], r_sum)
        alpha[i] = a0[i] + min(max(d, lo[i]), hi[i])
    for j in range(12):
        i = j % 6
        s0 = math.sin(a0[i])
        c0 = math.cos(a0[i])
        r = z[j]
        t = z[12 + j]
        us = (r * s0 + t * c0) * omega_max
        uc = (r * c0 - t * s0) * omega_max
        u[2 * j] = us
        u[2 * j + 1] = uc
        ap = alpha[i] if project_new else a_meas[i]
        om = math.sin(ap) * us + math.cos(ap) * uc
        omega_sq[j] = min(max(om, 0.0), omega_max)
