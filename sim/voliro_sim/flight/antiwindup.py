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

Saturation-aware integration per wrench direction (PX4's rate controller does the same per axis
with its allocator's saturation flags). The last allocation's *unmet wrench* is what its rotor
clamps took away: each rotor at a bound (Omega_j = 0 or Omega_max) lost the difference between
its unclamped projection Omega~_j = sin(a_i) u_2j + cos(a_i) u_2j+1 (a_i the angle it was
projected onto) and its command, along its column of the effectiveness:

    dw = sum_j (Omega~_j - Omega_j) (sin(a_i) A[:, 2j] + cos(a_i) A[:, 2j+1])   (body frame)

An integrator step that would ask for more wrench along dw (its force part in the world frame
for the e_p integrator, its torque part through J for the e_R integrator) loses its component
along dw; the rest integrates. So a vehicle whose rotors saturate upwards stops winding its
vertical integral but keeps correcting a lateral or attitude error, and any integral may always
unwind. Without a clamped rotor dw = 0 and nothing changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from voliro_core.model import VehicleModel
from voliro_core.model.params import VehicleParams

from voliro_sim.physics.layout import FloatArray

ENVELOPE_DIRECTIONS = 500  # Fibonacci directions: the minima converge to 0.1 % by here

# Layout of the integrator state (ControlLaw and flight.fastctrl share it): the integrated e_p
# (world, m s) and e_R (body, rad s), then the last allocation's unmet force (world, N) and
# unmet torque (body, N m).
I_P, I_R, I_DF, I_DT, I_SIZE = 0, 3, 6, 9, 12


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


def unmet_wrench(
    A: FloatArray, u: FloatArray, omega_sq: FloatArray, alpha_proj: FloatArray,
    omega_sq_max: float,
) -> FloatArray:
    """The wrench (body, (6,)) the rotor clamps removed from an allocation (module doc).

    A: (6, 24) allocation matrix; u: (24,) the allocation's A^+ w; omega_sq: (12,) the clamped
    rotor commands; alpha_proj: (6,) the tilt angles the rotor speeds were projected onto."""
    dw = np.zeros(6)
    for j in range(12):
        if 0.0 < omega_sq[j] < omega_sq_max:
            continue  # not at a bound: it delivers its whole projection
        sa, ca = math.sin(alpha_proj[j % 6]), math.cos(alpha_proj[j % 6])
        lost = sa * u[2 * j] + ca * u[2 * j + 1] - omega_sq[j]
        dw += lost * (sa * A[:, 2 * j] + ca * A[:, 2 * j + 1])
    return dw


def limit_step(step: FloatArray, unmet: FloatArray, weight: FloatArray) -> FloatArray:
    """An integrator step without its part that would ask for more of the unmet wrench.

    The integral enters the wrench as -diag(weight) * integral (weight: 1 for the position
    integrator in the world frame, J's diagonal for the attitude integrator), so the step asks
    for c = -weight * step more wrench; when c points into ``unmet`` its component along
    ``unmet`` is removed (in wrench space) and the rest is returned."""
    n2 = float(unmet @ unmet)
    c = -weight * step
    along = float(c @ unmet)
    if n2 == 0.0 or along <= 0.0:
        return step
    return -(c - (along / n2) * unmet) / weight
