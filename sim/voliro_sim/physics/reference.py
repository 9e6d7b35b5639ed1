"""The physics step in plain numpy: the reference the compiled step is checked and timed against.

Same equations and the same flat buffers as ``physics.step`` (see its pipeline), written the way
one would without a JIT: vectorised numpy with small temporary arrays. Tests assert that both
agree to rounding; ``benchmarks/bench_sim.py`` times both in the same run.
"""

from __future__ import annotations

import math

import numpy as np
from voliro_core.so3 import quat_to_rot

from voliro_sim.physics.layout import (
    C_ALPHA,
    C_ARMED,
    C_EXT_F,
    C_EXT_T,
    C_ROTOR,
    C_WIND,
    H_OMEGA,
    H_POS,
    H_QUAT,
    H_VEL,
    O_BAT_I,
    O_BAT_V,
    O_CURRENT,
    O_POWER,
    O_THRUST,
    O_WRENCH,
    P_AF_COS,
    P_AF_LOSS,
    P_AF_ON,
    P_ARM_INERTIA,
    P_ARM_POS,
    P_BAT_CAP,
    P_BAT_CELLS,
    P_BAT_R,
    P_CABLE_LIM,
    P_CD,
    P_CDA,
    P_CELL_EMPTY,
    P_CELL_FULL,
    P_CF,
    P_COM,
    P_CRASH_COS,
    P_CRASH_SPEED,
    P_DOWN,
    P_DT,
    P_G,
    P_INERTIA,
    P_MASS,
    P_OMEGA_MAX,
    P_POWER_IDLE,
    P_POWER_K,
    P_RHO,
    P_ROTOR_GAIN,
    P_ROTOR_INERTIA,
    P_SERVO_GAIN,
    P_SERVO_STEP,
    P_SPIN,
    P_TILT_AX,
    P_TORQUE_GAIN,
    P_UP,
    X_ALPHA,
    X_ALPHA_RATE,
    X_CHARGE,
    X_CRASHED,
    X_ENERGY,
    X_HIST_IDX,
    X_LANDED,
    X_OMEGA,
    X_POS,
    X_QUAT,
    X_ROTOR,
    X_VEL,
    FloatArray,
)

N_ARMS = 6
ARM = np.arange(12) % N_ARMS


def _derivative(
    s: FloatArray, force_b: FloatArray, torque_b: FloatArray, force_w: FloatArray,
    wind_w: FloatArray, prm: FloatArray,
) -> FloatArray:
    q, w = s[6:10], s[10:13]
    J = prm[P_INERTIA : P_INERTIA + 3]
    rel = wind_w - s[3:6]
    drag = 0.5 * prm[P_RHO] * prm[P_CDA] * np.linalg.norm(rel) * rel
    acc = (quat_to_rot(q) @ force_b + force_w + drag) / prm[P_MASS]
    acc[2] -= prm[P_G]
    Omega = np.array(
        [[0.0, -w[0], -w[1], -w[2]], [w[0], 0.0, w[2], -w[1]],
         [w[1], -w[2], 0.0, w[0]], [w[2], w[1], -w[0], 0.0]]
    )
    q_dot = 0.5 * Omega @ q
    w_dot = (torque_b - np.cross(w, J * w)) / J
    return np.concatenate([s[3:6], acc, q_dot, w_dot])


def reference_step(
    x: FloatArray, cmd: FloatArray, prm: FloatArray, out: FloatArray, hist: FloatArray
) -> None:
    """One physics step, in place, numerically equivalent to ``physics.step.physics_step``."""
    dt = prm[P_DT]
    powered = cmd[C_ARMED] > 0.5 and x[X_CRASHED] < 0.5
    # rotors
    w = x[X_ROTOR : X_ROTOR + 12]
    target = np.clip(cmd[C_ROTOR : C_ROTOR + 12], 0.0, prm[P_OMEGA_MAX])
    if not powered:
        target = np.zeros(12)
    dw = (target - w) * np.where(target > w, prm[P_UP], prm[P_DOWN])
    w += dw
    rotor_acc = dw / dt
    # servos (stopped at the cable's end)
    alpha = x[X_ALPHA : X_ALPHA + 6]
    lim = prm[P_SERVO_STEP]
    d = np.clip((cmd[C_ALPHA : C_ALPHA + 6] - alpha) * prm[P_SERVO_GAIN], -lim, lim)
    a_new = np.clip(alpha + d, -prm[P_CABLE_LIM], prm[P_CABLE_LIM])
    rate = (a_new - alpha) / dt
    tilt_acc = (rate - x[X_ALPHA_RATE : X_ALPHA_RATE + 6]) / dt
    alpha[:] = a_new
    x[X_ALPHA_RATE : X_ALPHA_RATE + 6] = rate
    # thrusts
    tilt_ax = prm[P_TILT_AX : P_TILT_AX + 18].reshape(6, 3)
    arm_pos = prm[P_ARM_POS : P_ARM_POS + 18].reshape(6, 3)
    t_dir = np.sin(alpha)[:, None] * tilt_ax
    t_dir[:, 2] += np.cos(alpha)
    thrust = prm[P_CF] * w * w * prm[P_ROTOR_GAIN : P_ROTOR_GAIN + 12]
    if prm[P_AF_ON] > 0.5:
        pair = thrust[:6] + thrust[6:]
        cos_cone = prm[P_AF_COS]
        diff = arm_pos[None, :, :] - arm_pos[:, None, :]  # [i, k] = p_k - p_i
        dist = np.linalg.norm(diff, axis=2)
        np.fill_diagonal(dist, 1.0)
        cos_a = -np.einsum("ij,ikj->ik", t_dir, diff) / dist
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.minimum(1.0, pair[:, None] / pair[None, :])
        active = (cos_a > cos_cone) & (pair[:, None] > 0.0) & (pair[None, :] > 0.0)
        np.fill_diagonal(active, False)
        depth = (cos_a - cos_cone) / (1.0 - cos_cone)
        loss = np.where(active, prm[P_AF_LOSS] * depth * ratio, 0.0).sum(axis=0)
        keep = 1.0 - np.minimum(loss, prm[P_AF_LOSS])
        thrust *= np.concatenate([keep, keep])
    out[O_THRUST : O_THRUST + 12] = thrust
    forces = thrust[:, None] * t_dir[ARM]
    spin_cd = prm[P_SPIN : P_SPIN + 12] * prm[P_CD] * prm[P_TORQUE_GAIN : P_TORQUE_GAIN + 12]
    force_b = forces.sum(axis=0)
    torque_o = (np.cross(arm_pos[ARM], forces) - spin_cd[:, None] * forces).sum(axis=0)
    # rotor angular momentum and arm reaction (physics.actuators)
    k = prm[P_ROTOR_INERTIA] * prm[P_SPIN : P_SPIN + 12]
    t_rot = t_dir[ARM]
    dt_dalpha = np.cos(alpha)[:, None] * tilt_ax
    dt_dalpha[:, 2] -= np.sin(alpha)
    h = (k * w)[:, None] * t_rot
    omega_b = x[X_OMEGA : X_OMEGA + 3]
    torque_o -= (np.cross(omega_b, h) + (k * rotor_acc)[:, None] * t_rot
                 + (k * w * rate[ARM])[:, None] * dt_dalpha[ARM]).sum(axis=0)
    arm_axes = arm_pos / np.linalg.norm(arm_pos, axis=1)[:, None]
    torque_o -= (prm[P_ARM_INERTIA] * tilt_acc[:, None] * arm_axes).sum(axis=0)
    out[O_WRENCH : O_WRENCH + 3] = force_b
    out[O_WRENCH + 3 : O_WRENCH + 6] = torque_o
    # power and battery
    f_free = prm[P_CF] * w * w
    power = prm[P_POWER_K] * f_free**1.5 + prm[P_POWER_IDLE] if powered else np.zeros(12)
    out[O_POWER : O_POWER + 12] = power
    total = float(power.sum())
    soc = max(0.0, 1.0 - x[X_CHARGE] / prm[P_BAT_CAP])
    v_oc = prm[P_BAT_CELLS] * (prm[P_CELL_EMPTY] + (prm[P_CELL_FULL] - prm[P_CELL_EMPTY]) * soc)
    r = prm[P_BAT_R]
    if r > 0.0:
        disc = v_oc * v_oc - 4.0 * r * total
        current = (v_oc - math.sqrt(disc)) / (2.0 * r) if disc > 0.0 else v_oc / (2.0 * r)
    else:
        current = total / v_oc
    v = v_oc - r * current
    out[O_BAT_V] = v
    out[O_BAT_I] = current
    out[O_CURRENT : O_CURRENT + 12] = power / v if v > 0.0 else 0.0
    x[X_CHARGE] += current * dt
    x[X_ENERGY] += v * current * dt
    # rigid body
    com = prm[P_COM : P_COM + 3]
    torque_c = torque_o - np.cross(com, force_b) + cmd[C_EXT_T : C_EXT_T + 3]
    force_w, wind_w = cmd[C_EXT_F : C_EXT_F + 3], cmd[C_WIND : C_WIND + 3]
    s0 = np.concatenate([x[X_POS : X_POS + 3], x[X_VEL : X_VEL + 3], x[X_QUAT : X_QUAT + 4],
                         x[X_OMEGA : X_OMEGA + 3]])
    k1 = _derivative(s0, force_b, torque_c, force_w, wind_w, prm)
    k2 = _derivative(s0 + 0.5 * dt * k1, force_b, torque_c, force_w, wind_w, prm)
    k3 = _derivative(s0 + 0.5 * dt * k2, force_b, torque_c, force_w, wind_w, prm)
    k4 = _derivative(s0 + dt * k3, force_b, torque_c, force_w, wind_w, prm)
    s = s0 + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    s[6:10] /= np.linalg.norm(s[6:10])
    x[X_POS : X_POS + 3], x[X_VEL : X_VEL + 3] = s[0:3], s[3:6]
    x[X_QUAT : X_QUAT + 4], x[X_OMEGA : X_OMEGA + 3] = s[6:10], s[10:13]
    # ground contact
    R = quat_to_rot(s[6:10])
    lift = float((R @ force_b)[2] + force_w[2])
    z_o = x[X_POS + 2] - (R @ com)[2]
    if z_o > 0.0:
        x[X_LANDED] = 0.0
    else:
        if x[X_LANDED] < 0.5:
            speed = float(np.linalg.norm(x[X_VEL : X_VEL + 3]))
            if speed > prm[P_CRASH_SPEED] or R[2, 2] < prm[P_CRASH_COS]:
                x[X_CRASHED] = 1.0
        x[X_POS + 2] -= z_o
        x[X_VEL + 2] = max(x[X_VEL + 2], 0.0)
        if lift < prm[P_MASS] * prm[P_G] or x[X_CRASHED] > 0.5:
            x[X_LANDED] = 1.0
            x[X_VEL : X_VEL + 3] = 0.0
            x[X_OMEGA : X_OMEGA + 3] = 0.0
            if x[X_CRASHED] < 0.5:
                qw, qx, qy, qz = x[X_QUAT : X_QUAT + 4]
                yaw = math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
                x[X_QUAT : X_QUAT + 4] = [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]
                x[X_POS + 2] -= x[X_POS + 2] - (quat_to_rot(x[X_QUAT : X_QUAT + 4]) @ com)[2]
        else:
            x[X_LANDED] = 0.0
    # history ring of the body origin
    idx = (int(x[X_HIST_IDX]) + 1) % hist.shape[0]
    x[X_HIST_IDX] = idx
    R = quat_to_rot(x[X_QUAT : X_QUAT + 4])
    omega = x[X_OMEGA : X_OMEGA + 3]
    hist[idx, H_POS : H_POS + 3] = x[X_POS : X_POS + 3] - R @ com
    hist[idx, H_VEL : H_VEL + 3] = x[X_VEL : X_VEL + 3] - R @ np.cross(omega, com)
    hist[idx, H_QUAT : H_QUAT + 4] = x[X_QUAT : X_QUAT + 4]
    hist[idx, H_OMEGA : H_OMEGA + 3] = omega
