"""Integral bounds of the flight software's integrators, derived from the vehicle's envelope.

The integrators (VX_KI_P on e_p, VX_KI_R on e_R; flight.control_law) exist to cancel steady
model errors, so their authority is bounded by what the actuators have left after the vehicle
holds its weight in its worst orientation:

    force margin   dF   = F_min - m g        (F_min: the allocator's force envelope minimum,
                                              voliro_core.analysis, the paper's 80 % limit)
    margin share   s    = dF / F_min         (fraction of the envelope left over)
    torque margin  dtau = s tau_min          (tau_min: the torque envelope minimum)

The integrals are clamped per axis, so their vector can reach sqrt(3) times one axis; each axis
gets a third of the margin's square:

    |int e_p| <= dF / (m sqrt 3 k_i,p)         |int e_R| <= dtau / (J_max sqrt 3 k_i,R)

with J_max the largest principal inertia (the clamp is one number for the three axes). VoliroX
(k_i,p = 40, k_i,R = 300): F_min 60.0 N, weight 39.2 N, dF 20.8 N -> 3.0 m/s^2 of integral
acceleration per axis (the robustness case needs ~1.5, (1.05 / 0.9125 - 1) g) -> 0.075 m s;
s = 0.35, tau_min 22.5 N m -> dtau 7.8 N m -> 4.5 N m per axis -> 0.083 rad s (a 1 cm CoM error
needs 0.4 N m). The old fixed 0.5 m s x 40 = 20 m/s^2 per axis was more than the whole envelope.

Saturation-aware (conditional) integration, as PX4's rate controller does with its allocator's
saturation flags: while the last allocation had a rotor at its speed limit, an axis integrates
only if that shrinks its integral (error and integral of opposite signs).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.model.params import VehicleParams

ENVELOPE_DIRECTIONS = 500  # Fibonacci directions: the minima converge to 0.1 % by here


@dataclass(frozen=True)
class IntegralAuthority:
    """Integral action allowed per axis: acceleration (m/s^2) and torque (N m)."""

    accel_m_s2: float
    torque_nm: float


@lru_cache(maxsize=8)
def _authority(params: VehicleParams) -> IntegralAuthority:
    from voliro_core.analysis import envelope_maps, summarize_maps

    model = VehicleModel(params)
    s = summarize_maps(model, envelope_maps(model, ENVELOPE_DIRECTIONS, "limit"), "limit")
    f_min, tau_min = float(s["force_min_N"]), float(s["torque_min_Nm"])
    margin = max(f_min - model.weight_n, 0.0)
    share = margin / f_min if f_min > 0.0 else 0.0
    root3 = math.sqrt(3.0)
    return IntegralAuthority(margin / (model.mass_kg * root3), share * tau_min / root3)


def integral_authority(model: VehicleModel) -> IntegralAuthority:
    return _authority(model.params)


def integral_limits(model: VehicleModel, ki_p: float, ki_r: float) -> tuple[float, float]:
    """Clamps of the integrated e_p (m s) and e_R (rad s) for the integral gains; a zero gain
    gets a zero clamp (the integrator is off)."""
    auth = integral_authority(model)
    j_max = float(np.max(np.diag(model.inertia_kg_m2)))
    lim_p = auth.accel_m_s2 / ki_p if ki_p > 0.0 else 0.0
    lim_r = auth.torque_nm / (j_max * ki_r) if ki_r > 0.0 else 0.0
    return lim_p, lim_r
