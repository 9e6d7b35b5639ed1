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
  Newton's method on the 5-dimensional dual for all directions at once; any dual point y gives
  a valid upper bound, the recovered primal a matching lower value, and the reported gap
  certifies the optimum. The SOCP lets the upper and lower rotor of an arm tilt independently;
  their columns differ only in the drag term (+-c_d), so the program is exact for c_d = 0 and a
  (tight, certified) upper bound on the true maximum otherwise, which is what the
  "allocator <= physical" comparison needs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from voliro_sim.allocation import allocate_steady, effectiveness_batch
from voliro_sim.analysis.sphere import FloatArray, unit_directions
from voliro_sim.model import VehicleModel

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


def _orthonormal_complement(e: FloatArray) -> FloatArray:
    """(N, 6, 5) orthonormal bases of the complement of unit rays e (N, 6), by Householder."""
    n = e.shape[0]
    sign = np.where(e[:, 0] >= 0.0, 1.0, -1.0)
    v = e.copy()
    v[:, 0] += sign
    H = (
        np.eye(6)[None]
        - 2.0 * v[:, :, None] * v[:, None, :] / np.einsum("ni,ni->n", v, v)[:, None, None]
    )
    basis: FloatArray = H[:, :, 1:]
    assert basis.shape == (n, 6, 5)
    return basis


def ray_maximum(
    B: FloatArray, radius: float, rays: FloatArray, newton_steps: int = 12
) -> RayMaximum:
    """max s s.t. B x = s e, ||x_j|| <= radius for the 2-column blocks x_j of x, per ray e.

    B: (6, 2m) with block j = columns 2j, 2j+1; rays: (N, 6) unit vectors. Dual Newton method
    with smoothing continuation (at most ``newton_steps`` per smoothing level; rays drop out
    once their Newton decrement is negligible), all rays at once; the result carries the dual
    bound and a feasible primal point exactly on the ray."""
    m = B.shape[1] // 2
    n_rays = rays.shape[0]
    Bj = B.reshape(6, m, 2)
    basis = _orthonormal_complement(rays)
    c0 = np.einsum("nk,kjc->njc", rays, Bj)  # (N, m, 2): B_j^T e
    G = np.einsum("nkp,kjc->njcp", basis, Bj)  # (N, m, 2, 5): B_j^T N
    G0, G1 = G[:, :, 0, :], G[:, :, 1, :]
    GtG = np.einsum("njcp,njcq->njpq", G, G).reshape(n_rays, m, 25)  # constant part of H
    z = np.zeros((n_rays, 5))
    scale = float(np.abs(B).max())
    ridge = 1e-12 * scale * np.eye(5)

    def coords(
        c0s: FloatArray, G0s: FloatArray, G1s: FloatArray, zz: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        zb = zz[:, None, :]
        return c0s[:, :, 0] + (G0s * zb).sum(axis=2), c0s[:, :, 1] + (G1s * zb).sum(axis=2)

    for eps_rel in (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
        eps = eps_rel * scale
        idx = np.arange(n_rays)
        for _ in range(newton_steps):
            c0s, G0s, G1s, zi = c0[idx], G0[idx], G1[idx], z[idx]
            a, b = coords(c0s, G0s, G1s, zi)
            nrm = np.sqrt(a * a + b * b + eps * eps)  # (n, m)
            ha, hb = a / nrm, b / nrm
            Gc = G0s * ha[..., None] + G1s * hb[..., None]  # (n, m, 5)
            grad = radius * Gc.sum(axis=1)
            # Hessian of sum_j ||c_j||_eps: sum_j (G_j^T G_j - Gc_j Gc_j^T) / n_j.
            inv_n = 1.0 / nrm
            W = Gc * np.sqrt(inv_n)[..., None]
            H = (inv_n[:, None, :] @ GtG[idx])[:, 0, :].reshape(-1, 5, 5)
            H = radius * (H - np.swapaxes(W, 1, 2) @ W) + ridge
            step = np.linalg.solve(H, grad[..., None])[..., 0]
            f0 = radius * nrm.sum(axis=1)
            slope = np.einsum("np,np->n", grad, step)  # Newton decrement^2
            live = slope > 1e-14 * f0  # the others have converged at this smoothing level
            idx, c0s, G0s, G1s = idx[live], c0s[live], G0s[live], G1s[live]
            zi, step, f0, slope = zi[live], step[live], f0[live], slope[live]
            if idx.size == 0:
                break
            t = np.ones(idx.size)
            todo = np.ones(idx.size, dtype=bool)
            for _ in range(30):  # backtracking line search, per ray
                trial = zi - t[:, None] * step
                ta, tb = coords(c0s, G0s, G1s, trial)
                f_trial = radius * np.sqrt(ta * ta + tb * tb + eps * eps).sum(axis=1)
                ok = todo & (f_trial <= f0 - 1e-4 * t * slope)
                zi[ok] = trial[ok]
                todo &= ~ok
                if not todo.any():
                    break
                t = np.where(todo, 0.5 * t, t)
            z[idx] = zi
            idx = idx[~todo]  # a ray whose line search failed is at round-off: stop it
    # Certificate. Dual: the unsmoothed objective at y = e + N z is an upper bound (weak duality).
    a, b = coords(c0, G0, G1, z)
    norm = np.sqrt(a * a + b * b)
    upper = radius * norm.sum(axis=1)
    # Primal: x_j = r c_j / ||c_j||_eps (inside the disks), moved onto the ray by the least-squares
    # correction B^+ (s e - B x), then scaled down until every block is inside its disk again.
    w = radius / np.sqrt(norm**2 + (1e-7 * scale) ** 2)
    x = np.stack([a * w, b * w], axis=2).reshape(n_rays, 2 * m)
    wrench = x @ B.T
    along = np.einsum("nk,nk->n", wrench, rays)
    off_ray = wrench - along[:, None] * rays
    x = x - off_ray @ np.linalg.pinv(B).T
    block = np.linalg.norm(x.reshape(n_rays, m, 2), axis=2).max(axis=1)
    shrink = np.minimum(1.0, radius / np.maximum(block, 1e-300))
    x = shrink[:, None] * x
    lower = np.einsum("nk,nk->n", x @ B.T, rays)
    return RayMaximum(upper=upper, lower=lower, residual=np.linalg.norm(off_ray, axis=1), primal=x)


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
