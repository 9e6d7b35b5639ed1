"""Rotor power, currents and the battery (compiled).

Each rotor draws P_j = k f_j^1.5 + P_idle, the vehicle model's momentum-theory curve
(``VehicleModel.rotor_power_w``; k and P_idle are packed from it), evaluated at the thrust the
rotor's speed would give in free air, c_f omega^2: a lower rotor in a wake turns as fast and
costs as much while giving less thrust. A disarmed ESC draws nothing.

Battery: the config's 6S packs in parallel as one bus; open-circuit voltage linear in the state
of charge between cell_empty_v and cell_full_v ([E]: a LiPo's curve is flat in the middle,
the linear model keeps the sag visible and monotonic), series resistance R. The bus current
for a load power P solves V_oc I - R I^2 = P; the terminal voltage V = V_oc - R I is what the
ESCs see, each rotor's current is P_j / V. Energy used is the integral of P.
"""

from __future__ import annotations

import math

import numba as nb

from voliro_sim.physics.layout import (
    C_ARMED,
    O_BAT_I,
    O_BAT_V,
    O_CURRENT,
    O_POWER,
    P_BAT_CAP,
    P_BAT_CELLS,
    P_BAT_R,
    P_CELL_EMPTY,
    P_CELL_FULL,
    P_CF,
    P_DT,
    P_POWER_IDLE,
    P_POWER_K,
    X_CHARGE,
    X_CRASHED,
    X_ENERGY,
    X_ROTOR,
    FloatArray,
)

N_ROTORS = 12


@nb.njit(cache=True, fastmath=False)
def open_circuit_voltage(x: FloatArray, prm: FloatArray) -> float:
    soc = max(0.0, 1.0 - x[X_CHARGE] / prm[P_BAT_CAP])
    v: float = prm[P_BAT_CELLS] * (
        prm[P_CELL_EMPTY] + (prm[P_CELL_FULL] - prm[P_CELL_EMPTY]) * soc
    )
    return v


@nb.njit(cache=True, fastmath=False)
def step_power(x: FloatArray, cmd: FloatArray, prm: FloatArray, out: FloatArray) -> None:
    """Rotor powers and currents, bus voltage and current; integrates charge and energy."""
    powered = cmd[C_ARMED] > 0.5 and x[X_CRASHED] < 0.5
    total = 0.0
    for j in range(N_ROTORS):
        w = x[X_ROTOR + j]
        p = 0.0
        if powered:  # a disarmed ESC does not drive: the rotor freewheels down unpowered
            f = prm[P_CF] * w * w
            p = prm[P_POWER_K] * f * math.sqrt(f) + prm[P_POWER_IDLE]
        out[O_POWER + j] = p
        total += p
    v_oc = open_circuit_voltage(x, prm)
    r = prm[P_BAT_R]
    if r > 0.0:
        disc = v_oc * v_oc - 4.0 * r * total
        # Beyond the pack's maximum power the current stops at V_oc / 2R (the sag is total).
        current = (v_oc - math.sqrt(disc)) / (2.0 * r) if disc > 0.0 else v_oc / (2.0 * r)
    else:
        current = total / v_oc
    v = v_oc - r * current
    out[O_BAT_V] = v
    out[O_BAT_I] = current
    for j in range(N_ROTORS):
        out[O_CURRENT + j] = out[O_POWER + j] / v if v > 0.0 else 0.0
    x[X_CHARGE] += current * prm[P_DT]
    x[X_ENERGY] += v * current * prm[P_DT]
