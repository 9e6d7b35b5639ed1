"""One physics step, compiled: the explicit pipeline of the simulated vehicle.

    rotors (first order) -> servos (rate-limited loop) -> thrusts (+ interference) -> wrench
    (+ rotor momentum and arm reaction torques) -> power and battery
    -> rigid body RK4 (+ wind drag, external wrench) -> ground contact
    -> history ring of the body origin (for the estimator's latency)

``advance`` runs n steps in one call so the Python side pays the call overhead once per
control period. ``physics.reference.reference_step`` is the same step in plain numpy.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from voliro_sim.physics.actuators import (
    rotor_momentum_torques,
    rotor_thrusts,
    rotor_wrench,
    step_rotors,
    step_servos,
)
from voliro_sim.physics.contact import ground_contact
from voliro_sim.physics.layout import (
    C_EXT_F,
    C_EXT_T,
    C_WIND,
    H_OMEGA,
    H_POS,
    H_QUAT,
    H_VEL,
    O_WRENCH,
    P_COM,
    X_HIST_IDX,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_VEL,
    FloatArray,
)
from voliro_sim.physics.power import step_power
from voliro_sim.physics.rigid_body import RK4_WORK_SIZE, quat_rotate, rb_rk4_step

# thrust directions (18) + airflow loss (6) + pair thrusts (6) + rotor (12) and tilt (6)
# accelerations of the step
ACT_WORK = 48
WORK_SIZE = ACT_WORK + RK4_WORK_SIZE + 12  # + torque (3), lift/temp vectors (9)


@nb.njit(cache=True, fastmath=False)
def record_history(x: FloatArray, prm: FloatArray, hist: FloatArray, tmp: FloatArray) -> None:
    """Push the body origin's pose and velocity into the ring (origin = CoM - R c)."""
    n = hist.shape[0]
    idx = (int(x[X_HIST_IDX]) + 1) % n
    x[X_HIST_IDX] = idx
    q = x[X_QUAT : X_QUAT + 4]
    c0, c1, c2 = prm[P_COM], prm[P_COM + 1], prm[P_COM + 2]
    quat_rotate(q, c0, c1, c2, tmp)
    w0, w1, w2 = x[X_OMEGA], x[X_OMEGA + 1], x[X_OMEGA + 2]
    for i in range(3):
        hist[idx, H_POS + i] = x[X_POS + i] - tmp[i]
    # v_origin = v_com - R (omega x c)
    quat_rotate(q, w1 * c2 - w2 * c1, w2 * c0 - w0 * c2, w0 * c1 - w1 * c0, tmp)
    for i in range(3):
        hist[idx, H_VEL + i] = x[X_VEL + i] - tmp[i]
        hist[idx, H_OMEGA + i] = x[X_OMEGA + i]
    for i in range(4):
        hist[idx, H_QUAT + i] = q[i]


@nb.njit(cache=True, fastmath=False)
def physics_step(
    x: FloatArray, cmd: FloatArray, prm: FloatArray, out: FloatArray, hist: FloatArray,
    work: FloatArray,
) -> None:
    """Advance the state x in place by one fixed step under the commands cmd."""
    act = work[0:ACT_WORK]
    rk = work[ACT_WORK : ACT_WORK + RK4_WORK_SIZE]
    torque = work[ACT_WORK + RK4_WORK_SIZE : ACT_WORK + RK4_WORK_SIZE + 3]
    tmp = work[ACT_WORK + RK4_WORK_SIZE + 3 : ACT_WORK + RK4_WORK_SIZE + 6]
    step_rotors(x, cmd, prm, act)
    step_servos(x, cmd, prm, act)
    rotor_thrusts(x, prm, out, act)
    rotor_wrench(prm, out, act)
    rotor_momentum_torques(x, prm, out, act)
    step_power(x, cmd, prm, out)
    f = out[O_WRENCH : O_WRENCH + 3]
    c0, c1, c2 = prm[P_COM], prm[P_COM + 1], prm[P_COM + 2]
    # Torque about the CoM: tau_origin - c x F_b, plus the external torque.
    torque[0] = out[O_WRENCH + 3] - (c1 * f[2] - c2 * f[1]) + cmd[C_EXT_T]
    torque[1] = out[O_WRENCH + 4] - (c2 * f[0] - c0 * f[2]) + cmd[C_EXT_T + 1]
    torque[2] = out[O_WRENCH + 5] - (c0 * f[1] - c1 * f[0]) + cmd[C_EXT_T + 2]
    rb_rk4_step(x, f, torque, cmd[C_EXT_F : C_EXT_F + 3], cmd[C_WIND : C_WIND + 3], prm, rk)
    quat_rotate(x[X_QUAT : X_QUAT + 4], f[0], f[1], f[2], tmp)
    lift = tmp[2] + cmd[C_EXT_F + 2]
    ground_contact(x, prm, lift, tmp)
    record_history(x, prm, hist, tmp)


@nb.njit(cache=True, fastmath=False)
def advance(
    x: FloatArray, cmd: FloatArray, prm: FloatArray, out: FloatArray, hist: FloatArray,
    work: FloatArray, n_steps: int,
) -> None:
    """n_steps physics steps with the commands held."""
    for _ in range(n_steps):
        physics_step(x, cmd, prm, out, hist, work)


def new_work() -> FloatArray:
    return np.zeros(WORK_SIZE)
