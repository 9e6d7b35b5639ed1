"""What the ground station derives from the vehicle's reported numbers: per-rotor and total
electrical power, rotor thrust and the live efficiency, read from a ``VehicleStateTracker``'s
public state (never written here).

Efficiency (NOTES.md note 4, Ryll 2016; the formulas of ``voliro_core.analysis.efficiency``):
    eta_P = P_ideal(||F_b||) / p with P_ideal = ``VehicleModel.ideal_power_w`` (the least
            power for the body force F_b = sum_j f_j t_arm(j)(alpha) the rotors produce; p_h,
            ``VehicleModel.hover_power_w``, in steady hover: the paper's p_h / p there) and p
            the measured electrical power: sum of V_i I_i over the 12 ESCs, or battery V * I
            where ESCs do not report. Not reported where F_b is not (no thrust or tilt).
    eta_f = ||sum_j f_j t_arm(j)(alpha)|| / sum_j f_j with the rotor thrust from its measured
            speed, f_j = c_f omega_j^2 (c_f = ``VehicleModel.c_f``, omega = rpm * 2 pi / 60), or,
            without rpm, from the rotor output (thrust fraction of full) times
            ``VehicleModel.rotor_full_thrust_n``; t_i from ``VehicleModel.thrust_directions`` at
            the measured tilt angles (commanded where measured ones are not reported).
Both are computed only while armed, not landed and with the rotors carrying at least
``AIRBORNE_THRUST_FRACTION`` of the weight (on the ground, and between touchdown and the
landed flag the rotors spin near idle: nothing is being carried).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
from voliro_core.analysis.efficiency import force_efficiency, power_efficiency, rotor_force_b

from voliro_gcs.state.models import EfficiencyState

if TYPE_CHECKING:
    from voliro_gcs.state.tracker import VehicleStateTracker

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
# H9 (issue 4, defect 3): efficiency only while the rotors carry at least this fraction of
# the weight; an analysis threshold shared with voliro_gcs.analysis (which imports it).
AIRBORNE_THRUST_FRACTION = 0.5


def rotor_power_w(tr: VehicleStateTracker) -> list[float | None]:
    """Each rotor's electrical power V * I (None where its ESC reports neither)."""
    return [
        v * i if v is not None and i is not None else None
        for v, i in zip(tr.rotor_voltage_v, tr.rotor_current_a, strict=True)
    ]


def total_power_w(tr: VehicleStateTracker) -> float | None:
    """The rotors' summed power, else the battery's V * I, else None."""
    powers = rotor_power_w(tr)
    if all(p is not None for p in powers):
        return float(sum(p for p in powers if p is not None))
    if tr.battery_voltage_v is not None and tr.battery_current_a is not None:
        return tr.battery_voltage_v * tr.battery_current_a
    return None


def rotor_thrust_n(tr: VehicleStateTracker) -> list[float] | None:
    """Per-rotor thrust from measured speed (or rotor output where rpm is missing)."""
    if all(r is not None for r in tr.rotor_rpm):
        c_f = tr.model.c_f
        return [c_f * (float(r or 0.0) * RPM_TO_RAD_S) ** 2 for r in tr.rotor_rpm]
    if all(o is not None for o in tr.rotor_output):
        full = tr.model.rotor_full_thrust_n
        return [float(o or 0.0) * full for o in tr.rotor_output]
    return None


def efficiency(tr: VehicleStateTracker) -> EfficiencyState | None:
    """eta_P and eta_f now (module docstring); None on the ground or where neither is known."""
    if not tr.armed or tr.landed is True:
        return None
    p = total_power_w(tr)
    eta_p = eta_f = None
    thrust = rotor_thrust_n(tr)
    if thrust is not None and sum(thrust) < AIRBORNE_THRUST_FRACTION * tr.model.weight_n:
        return None  # touchdown / spin-down: not flying, whatever the landed flag says
    alpha = tr.tilt_meas_rad if all(a is not None for a in tr.tilt_meas_rad) else tr.tilt_cmd_rad
    if thrust is not None and all(a is not None for a in alpha):
        force_b = rotor_force_b(tr.model, [float(a or 0.0) for a in alpha], thrust)
        eta_f = _finite(force_efficiency(force_b, sum(thrust)))
        if p is not None:
            force_n = float(np.linalg.norm(force_b))
            eta_p = _finite(power_efficiency(tr.model, p, force_n))
    if eta_p is None and eta_f is None:
        return None
    return EfficiencyState(eta_p=eta_p, eta_f=eta_f)


def _finite(value: np.ndarray[Any, Any]) -> float | None:
    """A core efficiency figure (NaN where undefined) as the state's optional float."""
    v = float(value)
    return v if math.isfinite(v) else None
