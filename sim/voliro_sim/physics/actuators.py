"""Rotors, tilt servos and the thrust they produce (compiled).

Rotors: first-order speed dynamics omega_dot = (omega_cmd - omega) / tau with separate spin-up
and spin-down time constants (vehicle config [N]), stepped exactly for the fixed step; the
command saturates at the physical limit, the speed at which a free rotor gives max_thrust_n.
Thrust c_f omega^2, drag torque -s_j c_d thrust along the thrust axis (the paper's A).

Unmodelled by the controller (both optional, SimConfig):
- coaxial interference: a lower rotor works in its upper rotor's wake and gives a constant
  fraction of its free thrust (``layout.coaxial_lower_factor``). The paper's calibration of a
  double-rotor unit on a test stand is why its A ignores it.
- airflow interference between arms (the paper's cartwheel remark): the wake of arm i leaves
  along -t_i; an arm k inside the cone of half-angle airflow_cone_deg about that ray loses up to
  airflow_loss_fraction of its thrust, linearly in the cosine inside the cone, scaled by how
  strong the source arm is relative to the one it hits.

Wake-aware drag torque (SimConfig.coaxial_wake_torque): the drag torque is
-s_j c_d g_j thrust_j with g_j = 1 for free rotors and, for a lower rotor in the wake, the
momentum-theory torque factor per unit of its reduced thrust (layout.lower_rotor_torque_factor).

Rotor angular momentum (SimConfig.rotor_gyroscopic): h_j = I_r s_j omega_j t_i; the body feels
-(omega_b x h_j) - dh_j/dt|body = -(omega_b x h_j) - I_r s_j (omegadot_j t_i + omega_j
alphadot_i dt_i/dalpha): the gyroscopic moment, the precession moment of a tilting spinning
rotor and the spin-up reaction torque. Arm reaction (SimConfig.arm_reaction_torque): the servo
accelerating its tilting unit pushes the body back, -I_arm alphaddot_i a_i (a_i the arm axis,
positive alpha turns about +a_i). Both from the vehicle TOML's inertias.

Tilt servos: rate-limited trackers, a position loop of bandwidth servo_bandwidth_rad_s whose
step is saturated at the servo's own speed servo_max_speed_rad_s (XL430-W250 no-load speed,
[D] in the vehicle TOML). The allocator's rate limit (rate_limit_rad_s, lower) shapes the
commands; the servo follows them with a lag of rate / bandwidth. The angle stops at the cable's
end, +-cable_limit_deg (SimConfig.cable_winding_limit).
"""

from __future__ import annotations

import math

import numba as nb

from voliro_sim.physics.layout import (
    C_ALPHA,
    C_ARMED,
    C_ROTOR,
    O_THRUST,
    O_WRENCH,
    P_AF_COS,
    P_AF_LOSS,
    P_AF_ON,
    P_ARM_INERTIA,
    P_ARM_POS,
    P_CABLE_LIM,
    P_CD,
    P_CF,
    P_DOWN,
    P_DT,
    P_OMEGA_MAX,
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
    X_CRASHED,
    X_OMEGA,
    X_ROTOR,
    FloatArray,
)

N_ARMS = 6
N_ROTORS = 12
W_ROTOR_ACC = 30  # work: (12) rotor accelerations of the step, rad/s^2
W_TILT_ACC = 42  # work: (6) tilt accelerations of the step, rad/s^2


@nb.njit(cache=True, fastmath=False)
def step_rotors(x: FloatArray, cmd: FloatArray, prm: FloatArray, work: FloatArray) -> None:
    """First-order rotor speeds toward the saturated command (0 when disarmed or crashed);
    the step's accelerations into work[W_ROTOR_ACC:]."""
    powered = cmd[C_ARMED] > 0.5 and x[X_CRASHED] < 0.5
    for j in range(N_ROTORS):
        target = 0.0
        if powered:
            target = min(max(cmd[C_ROTOR + j], 0.0), prm[P_OMEGA_MAX])
        w = x[X_ROTOR + j]
        gain = prm[P_UP] if target > w else prm[P_DOWN]
        x[X_ROTOR + j] = w + (target - w) * gain
        work[W_ROTOR_ACC + j] = (target - w) * gain / prm[P_DT]


@nb.njit(cache=True, fastmath=False)
def step_servos(x: FloatArray, cmd: FloatArray, prm: FloatArray, work: FloatArray) -> None:
    """Position loop with a rate-limited step, stopped at the cable's end; records the tilt
    rate of the step and its acceleration (work[W_TILT_ACC:])."""
    lim = prm[P_SERVO_STEP]
    cable = prm[P_CABLE_LIM]
    dt = prm[P_DT]
    for i in range(N_ARMS):
        a = x[X_ALPHA + i]
        d = (cmd[C_ALPHA + i] - a) * prm[P_SERVO_GAIN]
        d = min(max(d, -lim), lim)
        a_new = min(max(a + d, -cable), cable)
        rate = (a_new - a) / dt
        work[W_TILT_ACC + i] = (rate - x[X_ALPHA_RATE + i]) / dt
        x[X_ALPHA + i] = a_new
        x[X_ALPHA_RATE + i] = rate


@nb.njit(cache=True, fastmath=False)
def rotor_thrusts(x: FloatArray, prm: FloatArray, out: FloatArray, work: FloatArray) -> None:
    """Per-rotor thrust (N) into out[O_THRUST:], with the interference factors applied.

    work[0:18] receives the arm thrust directions t_i (6, 3) in the body frame.
    """
    for i in range(N_ARMS):
        s = math.sin(x[X_ALPHA + i])
        c = math.cos(x[X_ALPHA + i])
        for k in range(3):
            work[3 * i + k] = s * prm[P_TILT_AX + 3 * i + k]
        work[3 * i + 2] += c
    for j in range(N_ROTORS):
        w = x[X_ROTOR + j]
        out[O_THRUST + j] = prm[P_CF] * w * w * prm[P_ROTOR_GAIN + j]
    if prm[P_AF_ON] > 0.5:
        loss = work[18:24]
        pair = work[24:30]
        for i in range(N_ARMS):
            loss[i] = 0.0
            pair[i] = out[O_THRUST + i] + out[O_THRUST + i + N_ARMS]
        cos_cone = prm[P_AF_COS]
        for i in range(N_ARMS):  # source of the wake
            if pair[i] <= 0.0:
                continue
            for k in range(N_ARMS):  # arm possibly inside it
                if k == i or pair[k] <= 0.0:
                    continue
                dx = prm[P_ARM_POS + 3 * k] - prm[P_ARM_POS + 3 * i]
                dy = prm[P_ARM_POS + 3 * k + 1] - prm[P_ARM_POS + 3 * i + 1]
                dz = prm[P_ARM_POS + 3 * k + 2] - prm[P_ARM_POS + 3 * i + 2]
                dn = math.sqrt(dx * dx + dy * dy + dz * dz)
                cos_a = -(work[3 * i] * dx + work[3 * i + 1] * dy + work[3 * i + 2] * dz) / dn
                if cos_a > cos_cone:
                    depth = (cos_a - cos_cone) / (1.0 - cos_cone)
                    loss[k] += prm[P_AF_LOSS] * depth * min(1.0, pair[i] / pair[k])
        for k in range(N_ARMS):
            keep = 1.0 - min(loss[k], prm[P_AF_LOSS])
            out[O_THRUST + k] *= keep
            out[O_THRUST + k + N_ARMS] *= keep


@nb.njit(cache=True, fastmath=False)
def rotor_wrench(prm: FloatArray, out: FloatArray, work: FloatArray) -> None:
    """Body wrench about the body origin from out[O_THRUST:] and the directions in work[0:18]."""
    for k in range(6):
        out[O_WRENCH + k] = 0.0
    for j in range(N_ROTORS):
        i = j % N_ARMS
        f = out[O_THRUST + j]
        tx, ty, tz = f * work[3 * i], f * work[3 * i + 1], f * work[3 * i + 2]
        px, py, pz = prm[P_ARM_POS + 3 * i], prm[P_ARM_POS + 3 * i + 1], prm[P_ARM_POS + 3 * i + 2]
        sd = prm[P_SPIN + j] * prm[P_CD] * prm[P_TORQUE_GAIN + j]
        out[O_WRENCH] += tx
        out[O_WRENCH + 1] += ty
        out[O_WRENCH + 2] += tz
        out[O_WRENCH + 3] += py * tz - pz * ty - sd * tx
        out[O_WRENCH + 4] += pz * tx - px * tz - sd * ty
        out[O_WRENCH + 5] += px * ty - py * tx - sd * tz


@nb.njit(cache=True, fastmath=False)
def rotor_momentum_torques(x: FloatArray, prm: FloatArray, out: FloatArray,
                           work: FloatArray) -> None:
    """Add the rotors' gyroscopic, precession and spin-up torques and the arms' reaction
    torque (module doc) to out[O_WRENCH + 3:]; work as after step_rotors/step_servos."""
    i_r = prm[P_ROTOR_INERTIA]
    i_a = prm[P_ARM_INERTIA]
    if i_r == 0.0 and i_a == 0.0:
        return
    w0, w1, w2 = x[X_OMEGA], x[X_OMEGA + 1], x[X_OMEGA + 2]
    for j in range(N_ROTORS):
        i = j % N_ARMS
        al = x[X_ALPHA + i]
        s, c = math.sin(al), math.cos(al)
        bx, by = prm[P_TILT_AX + 3 * i], prm[P_TILT_AX + 3 * i + 1]
        bz = prm[P_TILT_AX + 3 * i + 2]
        tx, ty, tz = s * bx, s * by, s * bz + c  # t_i
        dx, dy, dz = c * bx, c * by, c * bz - s  # dt_i / dalpha_i
        k = i_r * prm[P_SPIN + j]
        spin = x[X_ROTOR + j]
        hx, hy, hz = k * spin * tx, k * spin * ty, k * spin * tz
        acc = k * work[W_ROTOR_ACC + j]
        prec = k * spin * x[X_ALPHA_RATE + i]
        out[O_WRENCH + 3] -= (w1 * hz - w2 * hy) + acc * tx + prec * dx
        out[O_WRENCH + 4] -= (w2 * hx - w0 * hz) + acc * ty + prec * dy
        out[O_WRENCH + 5] -= (w0 * hy - w1 * hx) + acc * tz + prec * dz
    if i_a > 0.0:
        for i in range(N_ARMS):
            px, py = prm[P_ARM_POS + 3 * i], prm[P_ARM_POS + 3 * i + 1]
            pz = prm[P_ARM_POS + 3 * i + 2]
            n = math.sqrt(px * px + py * py + pz * pz)
            m = i_a * work[W_TILT_ACC + i] / n
            out[O_WRENCH + 3] -= m * px
            out[O_WRENCH + 4] -= m * py
            out[O_WRENCH + 5] -= m * pz
