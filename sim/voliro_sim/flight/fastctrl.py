"""The control period's arithmetic compiled: controller (eq. f_d) + integral action + allocation.

A compiled copy of ``voliro_sim.control.GeometricController.update`` (with its
``include_coriolis`` and ``angular_feedforward`` options), the flight software's integrators,
and the allocation step through the allocator's own compiled kernel
(``voliro_core.allocation._kernels.paper_step`` on the allocator's ``kernel_arrays()``), fused
into one call so that the 250 Hz loop pays the Python dispatch once. ``flight.control_law``
keeps the plain path (controller object + allocator object) selectable with
``use_compiled = False``; tests assert both agree.

Buffers: est (13) = p, v, q (wxyz), omega (body); sp (19) = p, v, a, q, omega, omega_dot as
``Trajectory.sample`` lays them out; integ (I_SIZE) = integrated e_p, e_R and the last
allocation's unmet force (world) and torque (body) in ``flight.antiwindup``'s layout;
alpha_cmd (6) = the previous tilt command, from which the rate limit steps (updated in place);
amat (6, 24) = the allocation matrix A (for the unmet wrench); res (R_SIZE).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from voliro_core.allocation import _kernels as alloc_kern
from voliro_core.model import VehicleModel
from voliro_core.types import KinematicState, Setpoint

from voliro_sim.flight.antiwindup import I_DF, I_DT, I_P, I_R
from voliro_sim.physics.layout import FloatArray

# cp: controller constants and gains
CP_MASS, CP_J, CP_COM, CP_G = 0, 1, 4, 7
CP_KP, CP_KV, CP_KR, CP_KW, CP_KIP, CP_KIR = 8, 9, 10, 11, 12, 13
CP_CORIOLIS, CP_FF, CP_INT_P_LIM, CP_INT_R_LIM = 14, 15, 16, 17
CP_SIZE = 18
# res: outputs
R_WRENCH, R_EP, R_ER, R_OMEGA, R_ALPHA, R_KALPHA = 0, 6, 9, 12, 24, 30
R_SIZE = 36


def pack_controller(model: VehicleModel, coriolis: bool, feedforward: bool) -> FloatArray:
    J = np.asarray(model.inertia_kg_m2)
    if not np.allclose(J, np.diag(np.diag(J))):
        raise ValueError("the compiled controller assumes a diagonal inertia (principal axes)")
    cp = np.zeros(CP_SIZE)
    cp[CP_MASS] = model.mass_kg
    cp[CP_J : CP_J + 3] = np.diag(J)
    cp[CP_COM : CP_COM + 3] = model.com_offset_m
    cp[CP_G] = model.gravity_m_s2
    cp[CP_CORIOLIS] = 1.0 if coriolis else 0.0
    cp[CP_FF] = 1.0 if feedforward else 0.0
    return cp


def pack_state(est: KinematicState, out: FloatArray) -> FloatArray:
    out[0:3] = est.position_m
    out[3:6] = est.velocity_m_s
    out[6:10] = est.quat_wxyz
    out[10:13] = est.angular_velocity_rad_s
    return out


def pack_setpoint(sp: Setpoint, out: FloatArray) -> FloatArray:
    out[0:3] = sp.position_m
    out[3:6] = sp.velocity_m_s
    out[6:9] = sp.acceleration_m_s2
    out[9:13] = sp.quat_wxyz
    out[13:16] = sp.angular_velocity_rad_s
    out[16:19] = sp.angular_acceleration_rad_s2
    return out


@nb.njit(cache=True, fastmath=False)
def _rot(q: FloatArray, R: FloatArray) -> None:
    w, x, y, z = q[0], q[1], q[2], q[3]
    R[0, 0] = 1 - 2 * (y * y + z * z)
    R[0, 1] = 2 * (x * y - w * z)
    R[0, 2] = 2 * (x * z + w * y)
    R[1, 0] = 2 * (x * y + w * z)
    R[1, 1] = 1 - 2 * (x * x + z * z)
    R[1, 2] = 2 * (y * z - w * x)
    R[2, 0] = 2 * (x * z - w * y)
    R[2, 1] = 2 * (y * z + w * x)
    R[2, 2] = 1 - 2 * (x * x + y * y)


@nb.njit(cache=True, fastmath=False)
def _limit_step(step: FloatArray, unmet: FloatArray, j_diag: FloatArray, weighted: bool) -> None:
    """flight.antiwindup.limit_step in place (weight J's diagonal if ``weighted``, else 1)."""
    n2 = 0.0
    along = 0.0
    for i in range(3):
        w = j_diag[i] if weighted else 1.0
        n2 += unmet[i] * unmet[i]
        along += -w * step[i] * unmet[i]
    if n2 == 0.0 or along <= 0.0:
        return
    k = along / n2
    for i in range(3):
        w = j_diag[i] if weighted else 1.0
        step[i] = -(-w * step[i] - k * unmet[i]) / w


@nb.njit(cache=True, fastmath=False)
def _unmet(amat: FloatArray, aout: FloatArray, alpha_proj: FloatArray, omega_sq_max: float,
           R: FloatArray, integ: FloatArray) -> None:
    """flight.antiwindup.unmet_wrench of the allocation in aout, its force rotated to the world
    frame, into integ[I_DF:I_DF + 6]."""
    dw = np.zeros(6)
    for j in range(12):
        om = aout[alloc_kern.OUT_OMEGA + j]
        if 0.0 < om < omega_sq_max:
            continue
        a = alpha_proj[j % 6]
        sa, ca = math.sin(a), math.cos(a)
        lost = sa * aout[alloc_kern.OUT_U + 2 * j] + ca * aout[alloc_kern.OUT_U + 2 * j + 1] - om
        for r in range(6):
            dw[r] += lost * (sa * amat[r, 2 * j] + ca * amat[r, 2 * j + 1])
    for i in range(3):
        integ[I_DF + i] = R[i, 0] * dw[0] + R[i, 1] * dw[1] + R[i, 2] * dw[2]
        integ[I_DT + i] = dw[3 + i]


@nb.njit(cache=True, fastmath=False)
def control_step(
    est: FloatArray, sp: FloatArray, cp: FloatArray, integ: FloatArray, integrate: bool,
    dt_s: float, pinv: FloatArray, arm_axes: FloatArray, bias: FloatArray, acfg: FloatArray,
    alpha_cmd: FloatArray, alpha_meas: FloatArray, amat: FloatArray, aout: FloatArray,
    res: FloatArray,
) -> float:
    """Wrench, errors, rotor speeds and tilt commands into res; returns k_t (-1: non-finite)."""
    R = np.empty((3, 3))
    Rs = np.empty((3, 3))
    _rot(est[6:10], R)
    _rot(sp[9:13], Rs)
    m = cp[CP_MASS]
    jx, jy, jz = cp[CP_J], cp[CP_J + 1], cp[CP_J + 2]
    ep = np.empty(3)
    ev = np.empty(3)
    for i in range(3):
        ep[i] = est[i] - sp[i]
        ev[i] = est[3 + i] - sp[3 + i]
    # E = R_sp^T R; e_R = vee(E - E^T) / 2
    E = Rs.T @ R
    eR0 = 0.5 * (E[2, 1] - E[1, 2])
    eR1 = 0.5 * (E[0, 2] - E[2, 0])
    eR2 = 0.5 * (E[1, 0] - E[0, 1])
    Rrel = R.T @ Rs
    ws = Rrel @ sp[13:16]
    w0, w1, w2 = est[10], est[11], est[12]
    ew0, ew1, ew2 = w0 - ws[0], w1 - ws[1], w2 - ws[2]
    acc = np.empty(3)
    for i in range(3):
        acc[i] = -cp[CP_KP] * ep[i] - cp[CP_KV] * ev[i] + sp[6 + i]
    acc[2] += cp[CP_G]
    fb = R.T @ acc
    if cp[CP_CORIOLIS] > 0.5:
        vb = R.T @ est[3:6]
        fb[0] += w1 * vb[2] - w2 * vb[1]
        fb[1] += w2 * vb[0] - w0 * vb[2]
        fb[2] += w0 * vb[1] - w1 * vb[0]
    for i in range(3):
        fb[i] *= m
    a0 = -cp[CP_KR] * eR0 - cp[CP_KW] * ew0
    a1 = -cp[CP_KR] * eR1 - cp[CP_KW] * ew1
    a2 = -cp[CP_KR] * eR2 - cp[CP_KW] * ew2
    if cp[CP_FF] > 0.5:
        wd = Rrel @ sp[16:19]
        a0 += wd[0] - (w1 * ws[2] - w2 * ws[1])
        a1 += wd[1] - (w2 * ws[0] - w0 * ws[2])
        a2 += wd[2] - (w0 * ws[1] - w1 * ws[0])
    c0, c1, c2 = cp[CP_COM], cp[CP_COM + 1], cp[CP_COM + 2]
    Jw0, Jw1, Jw2 = jx * w0, jy * w1, jz * w2
    wrench = np.empty(6)
    wrench[0], wrench[1], wrench[2] = fb[0], fb[1], fb[2]
    wrench[3] = jx * a0 + (w1 * Jw2 - w2 * Jw1) + (c1 * fb[2] - c2 * fb[1])
    wrench[4] = jy * a1 + (w2 * Jw0 - w0 * Jw2) + (c2 * fb[0] - c0 * fb[2])
    wrench[5] = jz * a2 + (w0 * Jw1 - w1 * Jw0) + (c0 * fb[1] - c1 * fb[0])
    # Integral action of the flight software (module doc of flight.control_law), without the
    # part of each step that asks for more of the last allocation's unmet wrench
    # (flight.antiwindup.limit_step).
    if integrate:
        lim_p, lim_r = cp[CP_INT_P_LIM], cp[CP_INT_R_LIM]
        step = np.empty(3)
        for i in range(3):
            step[i] = ep[i] * dt_s
        _limit_step(step, integ[I_DF : I_DF + 3], cp[CP_J : CP_J + 3], False)
        for i in range(3):
            integ[I_P + i] = min(max(integ[I_P + i] + step[i], -lim_p), lim_p)
        step[0], step[1], step[2] = eR0 * dt_s, eR1 * dt_s, eR2 * dt_s
        _limit_step(step, integ[I_DT : I_DT + 3], cp[CP_J : CP_J + 3], True)
        for i in range(3):
            integ[I_R + i] = min(max(integ[I_R + i] + step[i], -lim_r), lim_r)
    ip = np.empty(3)
    for i in range(3):
        ip[i] = cp[CP_KIP] * integ[I_P + i]
    ipb = R.T @ ip
    for i in range(3):
        wrench[i] -= m * ipb[i]
    wrench[3] -= jx * cp[CP_KIR] * integ[I_R]
    wrench[4] -= jy * cp[CP_KIR] * integ[I_R + 1]
    wrench[5] -= jz * cp[CP_KIR] * integ[I_R + 2]
    k_t = alloc_kern.paper_step(pinv, arm_axes, bias, acfg, wrench, alpha_cmd, alpha_meas, True,
                                dt_s, aout)
    _unmet(amat, aout, alpha_meas, acfg[alloc_kern.CFG_OMEGA_MAX], R, integ)
    for i in range(6):
        alpha_cmd[i] = aout[alloc_kern.OUT_ALPHA + i]
        res[R_WRENCH + i] = wrench[i]
        res[R_ALPHA + i] = aout[alloc_kern.OUT_ALPHA + i]
        res[R_KALPHA + i] = aout[alloc_kern.OUT_K_ALPHA + i]
    for i in range(3):
        res[R_EP + i] = ep[i]
    res[R_ER], res[R_ER + 1], res[R_ER + 2] = eR0, eR1, eR2
    for j in range(12):
        res[R_OMEGA + j] = math.sqrt(max(aout[alloc_kern.OUT_OMEGA + j], 0.0))
    return k_t
