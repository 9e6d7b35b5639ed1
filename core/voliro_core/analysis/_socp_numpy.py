"""The envelope SOCP solver of ``_socp.solve_rays``, vectorised over rays with numpy.

Without numba (the ground station's install) the scalar kernel runs as plain Python, about
0.1 s per ray, so the 2,000-ray maps and the validation's envelope table would take minutes.
This twin takes the same steps for all rays at once: the same Householder basis, the same
Newton iterations with smoothing continuation and backtracking (each ray leaves a smoothing
level exactly where the scalar kernel would), the same certificate and the same two primal
candidates. Only the summation order differs, so results agree to rounding
(tests/core/test_socp_numpy.py).
"""

from __future__ import annotations

import numpy as np

from voliro_core.analysis.sphere import FloatArray

LINE_SEARCH_HALVINGS = 30
ARMIJO = 1e-4
FREE_ROTOR_FRACTION = 1e-3  # |c_j| below this fraction of the largest: inside its disk


def _complement_basis(rays: FloatArray) -> FloatArray:
    """(N, 6, 5): columns 1..5 of the Householder reflection mapping each ray to -+e_0."""
    v = rays.copy()
    v[:, 0] += np.where(rays[:, 0] >= 0.0, 1.0, -1.0)
    vv = np.einsum("nk,nk->n", v, v)
    basis = np.broadcast_to(np.eye(6)[:, 1:], (rays.shape[0], 6, 5)).copy()
    basis -= 2.0 * v[:, :, None] * v[:, None, 1:] / vv[:, None, None]
    return basis


def _objective(
    c0: FloatArray, G: FloatArray, z: FloatArray, radius: float, eps: float
) -> FloatArray:
    c = c0 + np.einsum("nmcp,np->nmc", G, z)
    result: FloatArray = radius * np.sqrt(np.einsum("nmc,nmc->nm", c, c) + eps * eps).sum(axis=1)
    return result


def _cholesky_solve(H: FloatArray, g: FloatArray) -> tuple[FloatArray, np.ndarray]:
    """Solve H x = g per ray; (x, ok) with ok False where H is not positive definite."""
    try:
        L = np.linalg.cholesky(H)
        ok = np.ones(H.shape[0], dtype=bool)
    except np.linalg.LinAlgError:  # some ray's H is not SPD: factor the rays one by one
        L = np.zeros_like(H)
        ok = np.zeros(H.shape[0], dtype=bool)
        for n in range(H.shape[0]):
            try:
                L[n] = np.linalg.cholesky(H[n])
                ok[n] = True
            except np.linalg.LinAlgError:
                L[n] = np.eye(H.shape[1])
    y = np.linalg.solve(L, g[:, :, None])
    x = np.linalg.solve(np.swapaxes(L, 1, 2), y)[:, :, 0]
    return x, ok


def _newton_level(
    c0: FloatArray,
    G: FloatArray,
    GtG: FloatArray,
    z: FloatArray,
    radius: float,
    eps: float,
    scale: float,
    newton_steps: int,
) -> None:
    """Newton steps on the eps-smoothed dual for every ray (z updated in place); a ray stops at
    this level on convergence, a non-SPD Hessian or a failed line search, as in the kernel."""
    active = np.ones(z.shape[0], dtype=bool)
    for _ in range(newton_steps):
        idx = np.flatnonzero(active)
        if idx.size == 0:
            return
        c0a, Ga, za = c0[idx], G[idx], z[idx]
        c = c0a + np.einsum("nmcp,np->nmc", Ga, za)
        nrm = np.sqrt(np.einsum("nmc,nmc->nm", c, c) + eps * eps)
        f0 = radius * nrm.sum(axis=1)
        gp = np.einsum("nmcp,nmc->nmp", Ga, c / nrm[:, :, None])
        grad = radius * gp.sum(axis=1)
        outer = GtG[idx] - gp[:, :, :, None] * gp[:, :, None, :]
        H = radius * np.einsum("nm,nmpq->npq", 1.0 / nrm, outer) + 1e-12 * scale * np.eye(5)
        step, spd = _cholesky_solve(H, grad)
        slope = np.einsum("np,np->n", grad, step)
        going = spd & (slope > 1e-14 * f0)
        accepted = np.zeros(idx.size, dtype=bool)
        t = np.ones(idx.size)
        trial = za.copy()
        pending = going.copy()
        for _ls in range(LINE_SEARCH_HALVINGS):
            p = np.flatnonzero(pending)
            if p.size == 0:
                break
            trial[p] = za[p] - t[p, None] * step[p]
            f_trial = _objective(c0a[p], Ga[p], trial[p], radius, eps)
            ok = f_trial <= f0[p] - ARMIJO * t[p] * slope[p]
            accepted[p[ok]] = True
            pending[p[ok]] = False
            t[p[~ok]] *= 0.5
        z[idx[accepted]] = trial[accepted]
        active[idx[~accepted]] = False


def _on_ray_value(
    B: FloatArray, B_pinv: FloatArray, radius: float, e: FloatArray, x: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Move each x (N, 2m) onto its ray (least-squares correction of the off-ray wrench) and
    scale it into the disks, in place; (value along the ray, off-ray norm before)."""
    w = x @ B.T
    along = np.einsum("nk,nk->n", w, e)
    w -= along[:, None] * e
    off = np.sqrt(np.einsum("nk,nk->n", w, w))
    x -= w @ B_pinv.T
    blocks = x.reshape(x.shape[0], -1, 2)
    block = np.sqrt(np.einsum("nmc,nmc->nm", blocks, blocks)).max(axis=1)
    shrink = np.where(block <= radius, 1.0, radius / np.where(block > 0.0, block, 1.0))
    value = np.einsum("nk,nk->n", x @ B.T, e)
    x *= shrink[:, None]
    return shrink * value, off


def _active_set_candidate(
    B: FloatArray, radius: float, e: FloatArray, x: FloatArray, norms: FloatArray
) -> FloatArray | None:
    """The kernel's second primal candidate for one ray: rotors with c_j ~ 0 free, the others
    saturated along c_j, free blocks and s by least squares. None when no rotor is free."""
    free = norms < FREE_ROTOR_FRACTION * norms.max()
    if not free.any():
        return None
    blocks = x.reshape(-1, 2).copy()
    hyp = np.maximum(np.hypot(blocks[:, 0], blocks[:, 1]), 1e-300)
    saturated = radius * blocks / hyp[:, None]
    blocks[~free] = saturated[~free]
    B_blocks = B.reshape(6, -1, 2)
    rhs = -np.einsum("kmc,mc->k", B_blocks[:, ~free], blocks[~free])
    M = np.concatenate([B_blocks[:, free].reshape(6, -1), -e[:, None]], axis=1)
    sol = np.linalg.lstsq(M, rhs, rcond=-1)[0]  # rcond as numba's lstsq (the kernel's)
    blocks[free] = sol[:-1].reshape(-1, 2)
    candidate: FloatArray = blocks.reshape(-1)
    return candidate


def solve_rays_numpy(
    B: FloatArray,
    B_pinv: FloatArray,
    radius: float,
    rays: FloatArray,
    eps_levels: FloatArray,
    final_eps: float,
    newton_steps: int,
    upper: FloatArray,
    lower: FloatArray,
    residual: FloatArray,
    primal: FloatArray,
) -> None:
    """Fill upper/lower/residual (N,) and primal (N, 2m) for the unit rays (N, 6); the
    signature and results of ``_socp.solve_rays``."""
    n_rays, n_cols = rays.shape[0], B.shape[1]
    m = n_cols // 2
    scale = float(np.abs(B).max())
    basis = _complement_basis(rays)
    c0 = (rays @ B).reshape(n_rays, m, 2)
    G = np.einsum("kc,nkp->ncp", B, basis).reshape(n_rays, m, 2, 5)
    GtG = np.einsum("nmcp,nmcq->nmpq", G, G)
    z = np.zeros((n_rays, 5))
    for level_eps in eps_levels:
        _newton_level(c0, G, GtG, z, radius, float(level_eps) * scale, scale, newton_steps)
    # Certificate: dual value (upper bound) and the primal x_j = r c_j / ||c_j||_eps.
    c = c0 + np.einsum("nmcp,np->nmc", G, z)
    norms = np.sqrt(np.einsum("nmc,nmc->nm", c, c))
    upper[:] = radius * norms.sum(axis=1)
    eps = final_eps * scale
    x = (c * (radius / np.sqrt(norms * norms + eps * eps))[:, :, None]).reshape(n_rays, n_cols)
    smoothed = x.copy()
    value, residual[:] = _on_ray_value(B, B_pinv, radius, rays, x)
    for n in range(n_rays):
        candidate = _active_set_candidate(B, radius, rays[n], smoothed[n], norms[n])
        if candidate is None:
            continue
        value2, _ = _on_ray_value(B, B_pinv, radius, rays[n : n + 1], candidate[None, :])
        if value2[0] > value[n]:
            value[n] = value2[0]
            x[n] = candidate  # corrected in place through the view passed above
    lower[:] = value
    primal[:] = x
