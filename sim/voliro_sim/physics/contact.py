"""Ground contact: a flat floor at z = 0 under the body origin (compiled).

The world origin is the take-off point with the vehicle standing on its gear, so the body
origin rests at z = 0. Contact is a hard, inelastic constraint applied after each RK4 step,
which is what makes landing neither sink nor bounce: the origin is projected back onto the floor
and the downward velocity removed. While the floor carries load (the vertical force of rotors
and disturbances is below the weight) the vehicle rests: static friction holds it, the gear
levels it (roll and pitch 0, yaw kept), velocities are zero. It lifts off as soon as the rotors
carry more than its weight.

Touching down faster than crash_speed_m_s or tilted more than crash_tilt_deg is a crash
(latched; the rotors are cut by the actuator step).
"""

from __future__ import annotations

import math

import numba as nb

from voliro_sim.physics.layout import (
    P_COM,
    P_CRASH_COS,
    P_CRASH_SPEED,
    P_G,
    P_MASS,
    X_CRASHED,
    X_LANDED,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_VEL,
    FloatArray,
)
from voliro_sim.physics.rigid_body import quat_rotate


@nb.njit(cache=True, fastmath=False)
def origin_height(x: FloatArray, prm: FloatArray, tmp: FloatArray) -> float:
    """z of the body origin: the CoM position minus R times the CoM offset."""
    quat_rotate(x[X_QUAT : X_QUAT + 4], prm[P_COM], prm[P_COM + 1], prm[P_COM + 2], tmp)
    return float(x[X_POS + 2] - tmp[2])


@nb.njit(cache=True, fastmath=False)
def ground_contact(x: FloatArray, prm: FloatArray, lift_n: float, tmp: FloatArray) -> None:
    """Apply the floor constraint after a step; lift_n is the upward non-gravity force (N)."""
    z_o = origin_height(x, prm, tmp)
    if z_o > 0.0:
        x[X_LANDED] = 0.0
        return
    if x[X_LANDED] < 0.5:  # touchdown in this step
        vx, vy, vz = x[X_VEL], x[X_VEL + 1], x[X_VEL + 2]
        speed = math.sqrt(vx * vx + vy * vy + vz * vz)
        qx, qy = x[X_QUAT + 1], x[X_QUAT + 2]
        cos_tilt = 1.0 - 2.0 * (qx * qx + qy * qy)  # R[2, 2]: body z against world z
        if speed > prm[P_CRASH_SPEED] or cos_tilt < prm[P_CRASH_COS]:
            x[X_CRASHED] = 1.0
    x[X_POS + 2] -= z_o
    if x[X_VEL + 2] < 0.0:
        x[X_VEL + 2] = 0.0
    if lift_n < prm[P_MASS] * prm[P_G] or x[X_CRASHED] > 0.5:
        x[X_LANDED] = 1.0
        for i in range(3):
            x[X_VEL + i] = 0.0
            x[X_OMEGA + i] = 0.0
        if x[X_CRASHED] < 0.5:
            w, qx, qy, qz = x[X_QUAT], x[X_QUAT + 1], x[X_QUAT + 2], x[X_QUAT + 3]
            yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
            x[X_QUAT] = math.cos(0.5 * yaw)
            x[X_QUAT + 1] = 0.0
            x[X_QUAT + 2] = 0.0
            x[X_QUAT + 3] = math.sin(0.5 * yaw)
            x[X_POS + 2] -= origin_height(x, prm, tmp)
    else:
        x[X_LANDED] = 0.0
