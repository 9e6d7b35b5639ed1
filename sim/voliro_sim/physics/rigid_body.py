"""6-DOF rigid body, the paper's eq. (1), integrated with fixed-step RK4 (compiled).

Newton-Euler about the centre of mass. Eq. (1) is written with body-frame velocities,
F_b = m (x_ddot_b + omega_b x x_dot_b); here the translation is integrated in the world frame,
m x_ddot = R F_b + F_ext + F_drag - m g z, which is the same equation rotated (NOTES.md typo 1:
the second x_dot_b of the paper is x_ddot_b). Rotation: J omega_dot = tau - omega x J omega,
q_dot = 1/2 q * (0, omega) with q wxyz body -> world, renormalised after every step.

The wrench of the actuators is held constant over a step (zero-order hold, as the rotors and
servos are stepped once per physics step); the wind drag is re-evaluated at every RK stage
because it depends on the velocity being integrated.
"""

from __future__ import annotations

import math

import numba as nb

from voliro_sim.physics.layout import (
    P_CDA,
    P_DT,
    P_G,
    P_INERTIA,
    P_MASS,
    P_RHO,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_VEL,
    FloatArray,
)

N_RB = 13  # p(3) v(3) q(4) omega(3)


@nb.njit(cache=True, fastmath=False)
def quat_rotate(q: FloatArray, v0: float, v1: float, v2: float, out: FloatArray) -> None:
    """out = R(q) v for q wxyz (body -> world)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    out[0] = (1 - 2 * (y * y + z * z)) * v0 + 2 * (x * y - w * z) * v1 + 2 * (x * z + w * y) * v2
    out[1] = 2 * (x * y + w * z) * v0 + (1 - 2 * (x * x + z * z)) * v1 + 2 * (y * z - w * x) * v2
    out[2] = 2 * (x * z - w * y) * v0 + 2 * (y * z + w * x) * v1 + (1 - 2 * (x * x + y * y)) * v2


@nb.njit(cache=True, fastmath=False)
def rb_derivative(
    s: FloatArray,
    force_b: FloatArray,
    torque_b: FloatArray,
    force_w: FloatArray,
    wind_w: FloatArray,
    prm: FloatArray,
    ds: FloatArray,
    tmp: FloatArray,
) -> None:
    """ds = d/dt of the rigid-body state s (13,) under body force/torque (about the CoM),
    world force at the CoM and the wind (for the drag force)."""
    m = prm[P_MASS]
    q = s[6:10]
    quat_rotate(q, force_b[0], force_b[1], force_b[2], tmp)
    # Quadratic drag of the airframe in the relative wind.
    rx = wind_w[0] - s[3]
    ry = wind_w[1] - s[4]
    rz = wind_w[2] - s[5]
    k = 0.5 * prm[P_RHO] * prm[P_CDA] * math.sqrt(rx * rx + ry * ry + rz * rz)
    ds[0] = s[3]
    ds[1] = s[4]
    ds[2] = s[5]
    ds[3] = (tmp[0] + force_w[0] + k * rx) / m
    ds[4] = (tmp[1] + force_w[1] + k * ry) / m
    ds[5] = (tmp[2] + force_w[2] + k * rz) / m - prm[P_G]
    w, x, y, z = q[0], q[1], q[2], q[3]
    p, qq, r = s[10], s[11], s[12]
    ds[6] = 0.5 * (-x * p - y * qq - z * r)
    ds[7] = 0.5 * (w * p + y * r - z * qq)
    ds[8] = 0.5 * (w * qq - x * r + z * p)
    ds[9] = 0.5 * (w * r + x * qq - y * p)
    jx, jy, jz = prm[P_INERTIA], prm[P_INERTIA + 1], prm[P_INERTIA + 2]
    ds[10] = (torque_b[0] - (jz - jy) * qq * r) / jx
    ds[11] = (torque_b[1] - (jx - jz) * r * p) / jy
    ds[12] = (torque_b[2] - (jy - jx) * p * qq) / jz


@nb.njit(cache=True, fastmath=False)
def rb_rk4_step(
    x: FloatArray,
    force_b: FloatArray,
    torque_b: FloatArray,
    force_w: FloatArray,
    wind_w: FloatArray,
    prm: FloatArray,
    work: FloatArray,
) -> None:
    """Advance the rigid-body part of x in place by prm[P_DT]; work is scratch (>= 6 * 13 + 3)."""
    dt = prm[P_DT]
    s0 = work[0:13]
    k1 = work[13:26]
    k2 = work[26:39]
    k3 = work[39:52]
    k4 = work[52:65]
    st = work[65:78]
    tmp = work[78:81]
    for i in range(3):
        s0[i] = x[X_POS + i]
        s0[3 + i] = x[X_VEL + i]
        s0[10 + i] = x[X_OMEGA + i]
    for i in range(4):
        s0[6 + i] = x[X_QUAT + i]
    rb_derivative(s0, force_b, torque_b, force_w, wind_w, prm, k1, tmp)
    for i in range(N_RB):
        st[i] = s0[i] + 0.5 * dt * k1[i]
    rb_derivative(st, force_b, torque_b, force_w, wind_w, prm, k2, tmp)
    for i in range(N_RB):
        st[i] = s0[i] + 0.5 * dt * k2[i]
    rb_derivative(st, force_b, torque_b, force_w, wind_w, prm, k3, tmp)
    for i in range(N_RB):
        st[i] = s0[i] + dt * k3[i]
    rb_derivative(st, force_b, torque_b, force_w, wind_w, prm, k4, tmp)
    for i in range(N_RB):
        st[i] = s0[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    n = math.sqrt(st[6] * st[6] + st[7] * st[7] + st[8] * st[8] + st[9] * st[9])
    for i in range(4):
        st[6 + i] /= n
    for i in range(3):
        x[X_POS + i] = st[i]
        x[X_VEL + i] = st[3 + i]
        x[X_OMEGA + i] = st[10 + i]
    for i in range(4):
        x[X_QUAT + i] = st[6 + i]


RK4_WORK_SIZE = 81
