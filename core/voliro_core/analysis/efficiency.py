"""Hover in every orientation: rotor thrusts, electrical power, eta_P and eta_f (paper Fig. 5).

For each body direction d_b, the vehicle hovers with gravity compensation F_b = m g d_b and
zero torque (i.e. the body is oriented so that "up" is d_b in the body frame). The allocation is
the steady-state pseudo-inverse projection (the paper's allocation without the k_t bias, whose
alternating tilt would cost efficiency in the horizontal hover the figure takes as reference).

    power_w = sum_j P(f_j)          (the vehicle config's rotor power curve)
    eta_p   = p_h / power_w         (NOTES.md typo 4: the efficiency in [0, 1])
    eta_f   = ||F_b|| / sum_j f_j   (Ryll 2016 wasted-force index)

eta_P in flight (``power_efficiency``): the paper defines eta_P = p_h / p for hover only, p_h
the best-case power of horizontal hover. Outside hover that ratio is not an efficiency: while
the rotors spin up on the ground or spin down after touchdown they carry 0.5-0.9 of the weight,
p is well below p_h and p_h / p reads up to ~2. The ground station and the simulator therefore
compare the measured power with the least power that produces the net force the rotors
produce at that moment,

    eta_P = P_ideal(||F_b||) / p,   P_ideal(F) = ``VehicleModel.ideal_power_w(F)``
            (12 rotors aligned with F, sharing it equally: 12 P(F / 12))

which is in [0, 1] wherever p follows the power curve (p = sum_j P(f_j) >= 12 P(sum f_j / 12)
>= P_ideal(||F_b||): the curve is convex and increasing, and ||F_b|| <= sum_j f_j), and equals
the paper's p_h / p in steady hover (||F_b|| = m g, P_ideal(m g) = p_h). The paper's form
stays available as ``reference="hover"``.

``power_efficiency``, ``force_efficiency`` and ``rotor_force_b`` are those formulas on their
own, vectorised: the ground station's live state and flight reports and the simulator's
flight metrics use them on measured power, thrusts and tilt angles.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from voliro_core.allocation import allocate_steady, effectiveness_batch
from voliro_core.analysis.sphere import FloatArray, unit_directions
from voliro_core.model import ARM_OF_ROTOR, VehicleModel

# "net_force": P_ideal(||F_b||) / p (the default, defined in every phase of a flight);
# "hover": the paper's p_h / p, equal to it in steady hover only.
EtaPReference = Literal["net_force", "hover"]


def power_efficiency(
    model: VehicleModel,
    power_w: ArrayLike,
    force_n: ArrayLike | None,
    reference: EtaPReference = "net_force",
) -> FloatArray:
    """eta_P per sample (module docstring): P_ideal(||F_b||) / p with ``force_n`` the
    magnitude ||F_b|| (...) N of the rotors' net force (``rotor_force_b``), or with
    ``reference="hover"`` the paper's p_h / p (``force_n`` unused, may be None). NaN where
    p <= 0, or p or the force is missing."""
    p = np.asarray(power_w, dtype=np.float64)
    if reference == "hover":
        ideal: FloatArray | float = model.hover_power_w
    else:
        if force_n is None:
            raise ValueError('power_efficiency: reference "net_force" needs the net force')
        ideal = model.ideal_power_w(force_n)  # NaN force -> NaN
    with np.errstate(invalid="ignore", divide="ignore"):
        eta: FloatArray = np.where(p > 0.0, ideal / p, np.nan)
    return eta


def force_efficiency(force_b_n: ArrayLike, total_thrust_n: ArrayLike) -> FloatArray:
    """eta_f = ||F_b|| / sum_j f_j (Ryll 2016) per sample: body force (..., 3) N and the sum
    of the rotor thrusts (...) N; NaN where there is no thrust or it is missing."""
    f = np.asarray(force_b_n, dtype=np.float64)
    total = np.asarray(total_thrust_n, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        eta: FloatArray = np.where(total > 0.0, np.linalg.norm(f, axis=-1) / total, np.nan)
    return eta


def rotor_force_b(model: VehicleModel, alpha_rad: ArrayLike, thrust_n: ArrayLike) -> FloatArray:
    """Body force sum_j f_j t_arm(j)(alpha) (..., 3) N of rotor thrusts (..., 12) N at tilt
    angles (..., 6) rad, t_i the arm's thrust direction (``VehicleModel.thrust_directions``)."""
    dirs = model.thrust_directions(alpha_rad)[..., ARM_OF_ROTOR, :]  # (..., 12, 3)
    f = np.asarray(thrust_n, dtype=np.float64)
    force: FloatArray = np.einsum("...j,...jk->...k", f, dirs)
    return force


@dataclass(frozen=True)
class HoverEfficiency:
    """Per-direction hover figures, N directions."""

    directions_b: FloatArray  # (N, 3) unit "up" direction in the body frame
    rotor_thrust_n: FloatArray  # (N, 12)
    alpha_rad: FloatArray  # (N, 6)
    power_w: FloatArray  # (N,)
    eta_p: FloatArray  # (N,) p_h / p
    eta_f: FloatArray  # (N,) ||F|| / sum f_i
    feasible: FloatArray  # (N,) bool as float: every rotor within the rotor limit
    hover_power_w: float  # p_h


def hover_efficiency(model: VehicleModel, directions_b: ArrayLike) -> HoverEfficiency:
    """Hover figures for gravity compensation along each body direction (N, 3)."""
    d = unit_directions(directions_b, "directions_b")
    wrenches = np.concatenate([model.weight_n * d, np.zeros_like(d)], axis=1)
    steady = allocate_steady(model, wrenches)
    thrust_n = model.c_f * steady.omega_sq
    achieved = np.einsum(
        "nij,nj->ni", effectiveness_batch(model, steady.alpha_rad), steady.omega_sq
    )
    power_w = model.rotor_power_w(thrust_n).sum(axis=1)
    feasible: FloatArray = np.all(
        thrust_n <= model.rotor_limit_thrust_n * (1.0 + 1e-9), axis=1
    ).astype(np.float64)
    return HoverEfficiency(
        directions_b=d,
        rotor_thrust_n=thrust_n,
        alpha_rad=steady.alpha_rad,
        power_w=power_w,
        eta_p=power_efficiency(model, power_w, None, reference="hover"),
        eta_f=force_efficiency(achieved[:, :3], thrust_n.sum(axis=1)),
        feasible=feasible,
        hover_power_w=model.hover_power_w,
    )
