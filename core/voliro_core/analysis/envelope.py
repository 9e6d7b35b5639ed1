"""Force and torque envelopes and condition-number maps over many directions (vectorised).

Two envelopes per quantity (docs/allocation.md has the derivations):

* ``*_allocator``: the paper's way. Allocate a unit wrench along the direction (A^+ w, tilt by
  atan2, Omega by projection, no inverted thrust), feed the commands forward through
  A_alpha(alpha) and scale them until the most loaded rotor reaches the rotor limit. The value is
  the achieved component along the direction.
* ``*_physical``: the largest s with s e in the set of wrenches the rotors can produce, over all
  tilt angles and thrusts (e = [d, 0] for force with zero torque, [0, d] for torque with zero
  force). Each rotor j contributes A_j u_j with u_j = Omega_j (sin alpha, cos alpha) anywhere
  in the disk ||u_j|| <= Omega_lim (alpha is unbounded and Omega in [0, Omega_lim]), which makes
  the problem the second-order cone program

      max s   s.t.   A u = s e,  ||u_j|| <= Omega_lim  (j = 0..11)

  with the dual  s* = min_{y : e.y = 1} Omega_lim sum_j ||A_j^T y||. It is solved here by
  Newton's method on the 5-dimensional dual (compiled ray by ray, or vectorised over rays
  without numba); any dual point y gives
  a valid upper bound, the recovered primal (active-set refined, moved exactly onto the ray,
  scaled into the disks) a feasible lower value, and their gap certifies the optimum.
  The SOCP lets the upper and lower rotor of an arm tilt independently;
  their columns differ only in the drag term (+-c_d), so the program is exact for c_d = 0 and a
  (tight, certified) upper bound on the true maximum otherwise, which is what the
  "allocator <= physical" comparison needs. Checked against the one-tilt-per-arm LP: equal to
  1e-7 for forces, within 0.09 % for torques (docs/allocation.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from voliro_core.allocation import allocate_steady, effectiveness_batch
from voliro_core.analysis._socp import EPS_LEVELS, FINAL_EPS_REL, solve_rays
from voliro_core.analysis._socp_numpy import solve_rays_numpy
from voliro_core.analysis.sphere import FloatArray, unit_directions
from voliro_core.jit import HAVE_NUMBA
from voliro_core.model import VehicleModel

Limit = Literal["limit", "full"]


def rotor_thrust_limit_n(model: VehicleModel, limit: Limit) -> float:
    """Per-rotor thrust bound: the paper's 80 % rotor limit or 100 % output."""
    if limit == "limit":
        return model.rotor_limit_thrust_n
    if limit == "full":
        return model.rotor_full_thrust_n
    raise ValueError(f"limit must be 'limit' or 'full', got {limit!r}")


def _rays(directions: ArrayLike, kind: Literal["force", "torque"]) -> FloatArray:
    d = unit_directions(directions)
    e = np.zeros((d.shape[0], 6))
    if kind == "force":
        e[:, :3] = d
    else:
        e[:, 3:] = d
    return e


# ------------------------------------------------------------------ the paper's way
def _allocator_envelope(
    model: VehicleModel, rays: FloatArray, limit: Limit, handled: bool
) -> FloatArray:
    thrust_max_n = rotor_thrust_limit_n(model, limit)
    steady = allocate_steady(model, rays, model.params.singularity if handled else None)
    achieved = np.einsum(
        "nij,nj->ni", effectiveness_batch(model, steady.alpha_rad), steady.omega_sq
    )
    peak = steady.omega_sq.max(axis=1) * model.c_f  # thrust of the most loaded rotor per unit
    scale = np.where(peak > 0.0, thrust_max_n / np.where(peak > 0.0, peak, 1.0), 0.0)
    along = np.einsum("ni,ni->n", achieved, rays)
    out: FloatArray = np.maximum(scale * along, 0.0)
    return out


def force_envelope_allocator(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", handled: bool = False
) -> FloatArray:
    """Max force (N) along each body direction (N, 3), zero torque, the paper's way.

    ``handled`` applies the k_t tilt bias of the singularity handling (default: the plain
    pseudo-inverse, as the paper's envelope figure)."""
    return _allocator_envelope(model, _rays(directions, "force"), limit, handled)


def torque_envelope_allocator(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", handled: bool = False
) -> FloatArray:
    """Max torque (N m) about each body direction (N, 3), zero force, the paper's way."""
    return _allocator_envelope(model, _rays(directions, "torque"), limit, handled)


# ------------------------------------------------------------------ physical maximum (SOCP)
@dataclass(frozen=True)
class RayMaximum:
    """Certified solution of the envelope SOCP along N rays.

    upper: dual value (a valid upper bound for every ray); lower: value of a feasible primal
    point exactly on the ray; residual: off-ray wrench of the raw recovered primal before its
    correction (same units as the envelope); primal: that feasible point, (N, 2m) blocks
    x_j = f_j (sin alpha_j, cos alpha_j) in the units of the radius (per-rotor thrust, N).
    """

    upper: FloatArray
    lower: FloatArray
    residual: FloatArray
    primal: FloatArray

    @property
    def relative_gap(self) -> FloatArray:
        return (self.upper - self.lower) / np.maximum(self.upper, 1e-300)


def ray_maximum(
    B: FloatArray, radius: float, rays: FloatArray, newton_steps: int = 12
) -> RayMaximum:
    """max s s.t. B x = s e, ||x_j|| <= radius for the 2-column blocks x_j of x, per ray e.

    B: (6, 2m) with block j = columns 2j, 2j+1; rays: (N, 6) unit vectors. Newton's method on
    the 5-dimensional dual with smoothing continuation (at most ``newton_steps`` per smoothing
    level), compiled, one ray after another (``_socp.solve_rays``), or without numba the same
    steps for all rays at once in numpy (``_socp_numpy``); the result carries the dual bound
    and a feasible primal point exactly on the ray."""
    B = np.ascontiguousarray(B, dtype=np.float64)
    e = np.ascontiguousarray(rays, dtype=np.float64)
    n = e.shape[0]
    upper, lower, residual = np.empty(n), np.empty(n), np.empty(n)
    primal = np.empty((n, B.shape[1]))
    solve = solve_rays if HAVE_NUMBA else solve_rays_numpy
    solve(
        B, np.ascontiguousarray(np.linalg.pinv(B)), float(radius), e,
        np.asarray(EPS_LEVELS), FINAL_EPS_REL, int(newton_steps), upper, lower, residual, primal,
    )  # fmt: skip
    return RayMaximum(upper=upper, lower=lower, residual=residual, primal=primal)


def _physical(model: VehicleModel, rays: FloatArray, limit: Limit, newton_steps: int) -> RayMaximum:
    # In thrust units: B = A / c_f maps per-rotor thrust vectors (N) to the wrench.
    B = model.allocation_matrix() / model.c_f
    return ray_maximum(B, rotor_thrust_limit_n(model, limit), rays, newton_steps)


def force_envelope_physical(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", newton_steps: int = 12
) -> FloatArray:
    """Max force (N) along each body direction (N, 3) with zero torque, over all tilt angles
    and rotor thrusts (certified SOCP optimum; see module docstring)."""
    return _physical(model, _rays(directions, "force"), limit, newton_steps).upper


def torque_envelope_physical(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", newton_steps: int = 12
) -> FloatArray:
    """Max torque (N m) about each body direction (N, 3) with zero force (certified SOCP)."""
    return _physical(model, _rays(directions, "torque"), limit, newton_steps).upper


def force_envelope_certificate(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", newton_steps: int = 12
) -> RayMaximum:
    """Upper/lower bounds and off-ray residual of the physical force envelope."""
    return _physical(model, _rays(directions, "force"), limit, newton_steps)


def torque_envelope_certificate(
    model: VehicleModel, directions: ArrayLike, limit: Limit = "limit", newton_steps: int = 12
) -> RayMaximum:
    """Upper/lower bounds and off-ray residual of the physical torque envelope."""
    return _physical(model, _rays(directions, "torque"), limit, newton_steps)


# ------------------------------------------------------------------ condition maps
def condition_map(model: VehicleModel, directions: ArrayLike, handled: bool) -> FloatArray:
    """cond(A_alpha) (N,) for the tilt angles the allocator settles at for a desired force
    (magnitude m g, zero torque) along each body direction; with or without the singularity
    handling (the paper's Fig. 2c and 2b). Numerically singular matrices give ~1e16 or inf."""
    d = unit_directions(directions)
    wrenches = np.concatenate([model.weight_n * d, np.zeros_like(d)], axis=1)
    steady = allocate_steady(model, wrenches, model.params.singularity if handled else None)
    A = effectiveness_batch(model, steady.alpha_rad)
    sv = np.linalg.svd(A, compute_uv=False)  # (N, 6)
    with np.errstate(divide="ignore"):
        cond: FloatArray = np.where(sv[:, -1] > 0.0, sv[:, 0] / sv[:, -1], np.inf)
    return cond
