"""Many control periods in one compiled call: the steady part of ``Simulator._control`` +
``FlightSoftware.update`` + the physics steps, for periods whose setpoints follow from time alone.

Per period, in the order of the Python path (``flight.simulator``, ``flight.firmware``):

    estimate (physics.estimator's kernel on pre-drawn noise) -> checks -> wind -> measured tilt
    (encoder) -> lead bound of the previous tilt command -> controller + integrators +
    allocation (flight.fastctrl.control_step) -> command -> physics steps (physics.step.advance)
    -> the metric row (flight.headless.TrackingMetrics' layout)

Anything the Python path would react to stops the call *before* that period (``EV_EVENT``):
a non-finite estimate, a crash, a battery threshold crossed, a change of the geofence breach
state (GF_MAX_HOR_DIST / GF_MAX_VER_DIST), the leash pulling the setpoint (profiles.leash);
the driver (``flight.fastloop``) runs that period in Python. After a period whose vehicle crashed
or left the headless flight's fence the call stops too (``EV_STOP``). The checks are the
Python path's comparisons on the same values, so a stop never changes what is flown.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from voliro_sim.flight import fastctrl as fc
from voliro_sim.physics.estimator import estimate_into
from voliro_sim.physics.layout import (
    C_ALPHA,
    C_ARMED,
    C_ROTOR,
    C_WIND,
    H_POS,
    H_QUAT,
    O_POWER,
    O_THRUST,
    O_WRENCH,
    P_BAT_CAP,
    X_ALPHA,
    X_CHARGE,
    X_CRASHED,
    X_ENERGY,
    X_HIST_IDX,
    FloatArray,
)
from voliro_sim.physics.step import physics_step

# Why a call stopped: all n periods run, before an event the Python path handles, after a
# period that crashed or left the headless fence, a non-finite desired wrench (ValueError).
EV_DONE, EV_EVENT, EV_STOP, EV_NONFINITE = 0, 1, 2, 3

# lim: the scalar limits of the call
L_LEASH_POS, L_LEASH_ATT, L_LEAD, L_DT_CTRL, L_ENC_STEP = 0, 1, 2, 3, 4
L_BAT_LOW, L_BAT_CRIT, L_GF_HOR, L_GF_VER, L_GF_BREACHED = 5, 6, 7, 8, 9
L_FENCE_HOR, L_FENCE_ALT, L_LANDED_H, L_LANDED_V, L_DT_PHYS = 10, 11, 12, 13, 14
L_SIZE = 15
# state (out): periods done, why, metric rows written, last k_t, on the ground, seeded
S_DONE, S_WHY, S_ROWS, S_KT, S_ON_GROUND = 0, 1, 2, 3, 4
S_SIZE = 5
ROW_SIZE = 29  # flight.headless._ROW


@nb.njit(cache=True, fastmath=False)
def pairwise_sum(a: FloatArray, i0: int, n: int) -> float:
    """numpy's add.reduce of a[i0:i0 + n] for n <= 128, in its order (pairwise_sum in numpy's
    loops_utils: eight partial sums combined pairwise, then the rest in sequence), so sums
    here are bit-equal to ``np.add.reduce`` in the Python path."""
    if n < 8:
        res = 0.0
        for i in range(n):
            res += a[i0 + i]
        return res
    r = np.empty(8)
    for j in range(8):
        r[j] = a[i0 + j]
    i = 8
    while i < n - (n % 8):
        for j in range(8):
            r[j] += a[i0 + i + j]
        i += 8
    total: float = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    while i < n:
        total += a[i0 + i]
        i += 1
    return total


@nb.njit(cache=True, fastmath=False)
def quat_angle(a: FloatArray, b: FloatArray) -> float:
    """voliro_core.so3.quat_angle_rad compiled (the twin; tests compare both)."""
    a0, a1, a2, a3 = a[0], a[1], a[2], a[3]
    b0, b1, b2, b3 = b[0], b[1], b[2], b[3]
    na = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2 + a3 * a3)
    nb_ = math.sqrt(b0 * b0 + b1 * b1 + b2 * b2 + b3 * b3)
    if not (0.0 < na < math.inf and 0.0 < nb_ < math.inf):
        return math.nan
    a0, a1, a2, a3 = a0 / na, a1 / na, a2 / na, a3 / na
    b0, b1, b2, b3 = b0 / nb_, b1 / nb_, b2 / nb_, b3 / nb_
    minus = (a0 - b0) ** 2 + (a1 - b1) ** 2 + (a2 - b2) ** 2 + (a3 - b3) ** 2
    plus = (a0 + b0) ** 2 + (a1 + b1) ** 2 + (a2 + b2) ** 2 + (a3 + b3) ** 2
    angle: float = 4.0 * math.asin(min(1.0, 0.5 * math.sqrt(min(minus, plus))))
    return angle


@nb.njit(cache=True, fastmath=False)
def run_periods(
    n: int, steps0: int, divider: int,
    x: FloatArray, cmd: FloatArray, prm: FloatArray, out: FloatArray, hist: FloatArray,
    work: FloatArray,
    noise: FloatArray, stds: FloatArray, winds: FloatArray, set_wind: bool,
    sps: FloatArray, record: np.ndarray, lim: FloatArray, seed_alpha: bool,
    cp: FloatArray, integ: FloatArray, pinv: FloatArray, arm_axes: FloatArray,
    bias: FloatArray, acfg: FloatArray, alpha_cmd: FloatArray, amat: FloatArray,
    aout: FloatArray, res: FloatArray,
    est: FloatArray, est_done: FloatArray, rows: FloatArray, state: FloatArray,
) -> None:
    """Up to n control periods (module doc); what happened in ``state`` (S_*), the last
    completed period's estimate in ``est_done``, the metric rows of the periods flagged in
    ``record`` in ``rows``."""
    nh = hist.shape[0]
    alpha_meas = np.empty(6)
    q_step = lim[L_ENC_STEP]
    done, why, nrow = 0, EV_DONE, 0
    for k in range(n):
        newest = int(x[X_HIST_IDX])
        estimate_into(hist, newest, (newest + 1) % nh, noise[k], stds, est)
        # FlightSoftware.update's checks, in its order; any that would act stops here.
        if not math.isfinite(pairwise_sum(est, 0, 13)) or x[X_CRASHED] > 0.5:
            why = EV_EVENT
            break
        speed = math.sqrt(est[3] ** 2 + est[4] ** 2 + est[5] ** 2)
        on_ground = est[2] < lim[L_LANDED_H] and speed < lim[L_LANDED_V]
        remaining = max(0.0, 1.0 - x[X_CHARGE] / prm[P_BAT_CAP])
        if remaining < lim[L_BAT_LOW] or remaining < lim[L_BAT_CRIT]:
            why = EV_EVENT
            break
        gf_hor, gf_ver = lim[L_GF_HOR], lim[L_GF_VER]
        breach = (not on_ground) and (
            (gf_hor > 0.0 and math.hypot(est[0], est[1]) > gf_hor)
            or (gf_ver > 0.0 and est[2] > gf_ver))
        if breach != (lim[L_GF_BREACHED] > 0.5):
            why = EV_EVENT
            break
        sp = sps[k]
        dist = math.sqrt((sp[0] - est[0]) ** 2 + (sp[1] - est[1]) ** 2 + (sp[2] - est[2]) ** 2)
        if not (dist <= lim[L_LEASH_POS] and quat_angle(sp[9:13], est[6:10]) <= lim[L_LEASH_ATT]):
            why = EV_EVENT
            break
        if set_wind:
            for i in range(3):
                cmd[C_WIND + i] = winds[k, i]
        for i in range(6):  # Simulator.alpha_meas_rad
            a = x[X_ALPHA + i]
            alpha_meas[i] = np.rint(a * (1.0 / q_step)) * q_step if q_step > 0.0 else a
        if seed_alpha and k == 0:
            for i in range(6):
                alpha_cmd[i] = alpha_meas[i]
        else:  # ControlLaw._bound_lead
            lead = lim[L_LEAD]
            for i in range(6):
                alpha_cmd[i] = min(max(alpha_cmd[i], alpha_meas[i] - lead), alpha_meas[i] + lead)
        k_t = fc.control_step(est, sp, cp, integ, not on_ground, lim[L_DT_CTRL], pinv, arm_axes,
                              bias, acfg, alpha_cmd, alpha_meas, amat, aout, res)
        if k_t < 0.0:
            why = EV_NONFINITE
            break
        for i in range(6):
            cmd[C_ALPHA + i] = res[fc.R_ALPHA + i]
        for j in range(12):
            cmd[C_ROTOR + j] = res[fc.R_OMEGA + j]
        cmd[C_ARMED] = 1.0
        for _ in range(divider):
            physics_step(x, cmd, prm, out, hist, work)
        done = k + 1
        for i in range(13):
            est_done[i] = est[i]
        state[S_KT] = k_t
        state[S_ON_GROUND] = 1.0 if on_ground else 0.0
        h = hist[int(x[X_HIST_IDX])]
        if record[k]:
            row = rows[nrow]
            for i in range(3):
                row[i] = h[H_POS + i]
                row[7 + i] = sp[i]
                row[14 + i] = est[i]
                row[24 + i] = out[O_WRENCH + i]
            for i in range(4):
                row[3 + i] = h[H_QUAT + i]
                row[10 + i] = sp[9 + i]
                row[17 + i] = est[6 + i]
            row[21] = x[X_ENERGY]
            row[22] = pairwise_sum(out, O_POWER, 12)
            row[23] = pairwise_sum(out, O_THRUST, 12)
            row[27] = (steps0 + done * divider) * lim[L_DT_PHYS]
            row[28] = 0.0
            nrow += 1
        if x[X_CRASHED] > 0.5 or math.hypot(h[H_POS], h[H_POS + 1]) > lim[L_FENCE_HOR] \
                or h[H_POS + 2] > lim[L_FENCE_ALT]:
            why = EV_STOP
            break
    state[S_DONE] = done
    state[S_WHY] = why
    state[S_ROWS] = nrow

