"""Compiled per-ray solver of the envelope SOCP (see ``envelope.ray_maximum``).

For each unit ray e (6,): max s s.t. B x = s e, ||x_j|| <= r for the 2-vectors x_j (m blocks).
Dual: s* = min_{y: e.y = 1} r sum_j ||B_j^T y||, y = e + N z with N an orthonormal basis of
e's complement (Householder). Newton's method on the smoothed dual sum_j sqrt(||c_j||^2 + eps^2)
with eps continuation and backtracking; then the certificate (dual value, feasible primal).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from voliro_core.jit import njit as _njit

_F = TypeVar("_F", bound=Callable[..., Any])

EPS_LEVELS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
FINAL_EPS_REL = 1e-7




@_njit
def _objective(c0: np.ndarray, G: np.ndarray, z: np.ndarray, radius: float, eps: float) -> float:
    m = c0.shape[0]
    total = 0.0
    for j in range(m):
        a = c0[j, 0]
        b = c0[j, 1]
        for p in range(5):
            a += G[j, 0, p] * z[p]
            b += G[j, 1, p] * z[p]
        total += math.sqrt(a * a + b * b + eps * eps)
    return radius * total


@_njit
def _solve_spd5(H: np.ndarray, g: np.ndarray, out: np.ndarray) -> bool:
    """Cholesky solve of the 5x5 SPD system H out = g (H overwritten)."""
    for c in range(5):
        acc = H[c, c]
        for k in range(c):
            acc -= H[c, k] * H[c, k]
        if not acc > 0.0:
            return False
        d = math.sqrt(acc)
        H[c, c] = d
        for r in range(c + 1, 5):
            acc = H[r, c]
            for k in range(c):
                acc -= H[r, k] * H[c, k]
            H[r, c] = acc / d
    for r in range(5):
        acc = g[r]
        for k in range(r):
            acc -= H[r, k] * out[k]
        out[r] = acc / H[r, r]
    for r in range(4, -1, -1):
        acc = out[r]
        for k in range(r + 1, 5):
            acc -= H[k, r] * out[k]
        out[r] = acc / H[r, r]
    return True


@_njit
def _on_ray_value(
    B: np.ndarray,
    B_pinv: np.ndarray,
    radius: float,
    e: np.ndarray,
    x: np.ndarray,
    w: np.ndarray,
) -> tuple[float, float]:
    """Move x onto the ray (least-squares correction B^+ of its off-ray wrench), scale it into
    the disks; x is modified in place. Returns (value along the ray, off-ray norm before)."""
    n_cols = x.shape[0]
    along = 0.0
    for k in range(6):
        acc = 0.0
        for col in range(n_cols):
            acc += B[k, col] * x[col]
        w[k] = acc
        along += acc * e[k]
    off = 0.0
    for k in range(6):
        w[k] -= along * e[k]
        off += w[k] * w[k]
    for col in range(n_cols):
        acc = 0.0
        for k in range(6):
            acc += B_pinv[col, k] * w[k]
        x[col] -= acc
    block = 0.0
    for j in range(n_cols // 2):
        block = max(block, math.sqrt(x[2 * j] ** 2 + x[2 * j + 1] ** 2))
    shrink = 1.0 if block <= radius else radius / block
    value = 0.0
    for k in range(6):
        acc = 0.0
        for col in range(n_cols):
            acc += B[k, col] * x[col]
        value += acc * e[k]
    for col in range(n_cols):
        x[col] *= shrink
    return shrink * value, math.sqrt(off)


@_njit
def solve_rays(
    B: np.ndarray,
    B_pinv: np.ndarray,
    radius: float,
    rays: np.ndarray,
    eps_levels: np.ndarray,
    final_eps: float,
    newton_steps: int,
    upper: np.ndarray,
    lower: np.ndarray,
    residual: np.ndarray,
    primal: np.ndarray,
) -> None:
    """Fill upper/lower/residual (N,) and primal (N, 2m) for the unit rays (N, 6)."""
    m = B.shape[1] // 2
    scale = 0.0
    for r in range(6):
        for c in range(2 * m):
            scale = max(scale, abs(B[r, c]))
    basis = np.empty((6, 5))
    v = np.empty(6)
    c0 = np.empty((m, 2))
    G = np.empty((m, 2, 5))
    z = np.empty(5)
    trial = np.empty(5)
    grad = np.empty(5)
    step = np.empty(5)
    H = np.empty((5, 5))
    x = np.empty(2 * m)
    x2 = np.empty(2 * m)
    norms = np.empty(m)
    w = np.empty(6)
    for n in range(rays.shape[0]):
        e = rays[n]
        # Householder: H = I - 2 v v^T / v.v maps e to -+e_0; columns 1..5 span e's complement.
        for k in range(6):
            v[k] = e[k]
        v[0] += 1.0 if e[0] >= 0.0 else -1.0
        vv = 0.0
        for k in range(6):
            vv += v[k] * v[k]
        for k in range(6):
            for p in range(5):
                basis[k, p] = (1.0 if k == p + 1 else 0.0) - 2.0 * v[k] * v[p + 1] / vv
        for j in range(m):
            for cc in range(2):
                col = 2 * j + cc
                acc = 0.0
                for k in range(6):
                    acc += B[k, col] * e[k]
                c0[j, cc] = acc
                for p in range(5):
                    acc = 0.0
                    for k in range(6):
                        acc += B[k, col] * basis[k, p]
                    G[j, cc, p] = acc
        for p in range(5):
            z[p] = 0.0
        for level in range(eps_levels.shape[0]):
            eps = eps_levels[level] * scale
            for _ in range(newton_steps):
                for p in range(5):
                    grad[p] = 0.0
                    for q in range(5):
                        H[p, q] = 0.0
                f0 = 0.0
                for j in range(m):
                    a = c0[j, 0]
                    b = c0[j, 1]
                    for p in range(5):
                        a += G[j, 0, p] * z[p]
                        b += G[j, 1, p] * z[p]
                    nrm = math.sqrt(a * a + b * b + eps * eps)
                    f0 += nrm
                    ha = a / nrm
                    hb = b / nrm
                    inv_n = 1.0 / nrm
                    for p in range(5):
                        gp = G[j, 0, p] * ha + G[j, 1, p] * hb
                        grad[p] += gp
                        for q in range(p + 1):
                            gq = G[j, 0, q] * ha + G[j, 1, q] * hb
                            gtg = G[j, 0, p] * G[j, 0, q] + G[j, 1, p] * G[j, 1, q]
                            H[p, q] += inv_n * (gtg - gp * gq)
                f0 *= radius
                for p in range(5):
                    grad[p] *= radius
                    for q in range(p + 1):
                        H[p, q] *= radius
                        H[q, p] = H[p, q]
                    H[p, p] += 1e-12 * scale
                if not _solve_spd5(H, grad, step):
                    break
                slope = 0.0
                for p in range(5):
                    slope += grad[p] * step[p]
                if not slope > 1e-14 * f0:
                    break  # converged at this smoothing level
                t = 1.0
                accepted = False
                for _ls in range(30):
                    for p in range(5):
                        trial[p] = z[p] - t * step[p]
                    if _objective(c0, G, trial, radius, eps) <= f0 - 1e-4 * t * slope:
                        accepted = True
                        break
                    t *= 0.5
                if not accepted:
                    break  # round-off level
                for p in range(5):
                    z[p] = trial[p]
        # Certificate: dual value (upper bound) and the primal x_j = r c_j / ||c_j||_eps.
        up = 0.0
        eps = final_eps * scale
        for j in range(m):
            a = c0[j, 0]
            b = c0[j, 1]
            for p in range(5):
                a += G[j, 0, p] * z[p]
                b += G[j, 1, p] * z[p]
            nrm = math.sqrt(a * a + b * b)
            norms[j] = nrm
            up += nrm
            s = radius / math.sqrt(nrm * nrm + eps * eps)
            x[2 * j] = a * s
            x[2 * j + 1] = b * s
        upper[n] = radius * up
        # Candidate 1: the smoothed primal, corrected onto the ray.
        for col in range(2 * m):
            x2[col] = x[col]
        value, off = _on_ray_value(B, B_pinv, radius, e, x, w)
        residual[n] = off
        # Candidate 2 (active set): rotors with c_j ~ 0 are strictly inside their disk at the
        # optimum; keep the others saturated along c_j and solve the free blocks and s by least
        # squares, then correct as above. The better feasible candidate is the lower value.
        c_max = 0.0
        for j in range(m):
            c_max = max(c_max, norms[j])
        n_free = 0
        for j in range(m):
            if norms[j] < 1e-3 * c_max:
                n_free += 1
        if n_free > 0:
            M = np.zeros((6, 2 * n_free + 1))
            rhs = np.zeros(6)
            col_free = 0
            for j in range(m):
                if norms[j] < 1e-3 * c_max:
                    for k in range(6):
                        M[k, col_free] = B[k, 2 * j]
                        M[k, col_free + 1] = B[k, 2 * j + 1]
                    col_free += 2
                else:
                    sa = radius * x2[2 * j] / max(math.hypot(x2[2 * j], x2[2 * j + 1]), 1e-300)
                    sb = radius * x2[2 * j + 1] / max(math.hypot(x2[2 * j], x2[2 * j + 1]), 1e-300)
                    x2[2 * j] = sa
                    x2[2 * j + 1] = sb
                    for k in range(6):
                        rhs[k] -= B[k, 2 * j] * sa + B[k, 2 * j + 1] * sb
            for k in range(6):
                M[k, 2 * n_free] = -e[k]
            sol = np.linalg.lstsq(M, rhs)[0]
            col_free = 0
            for j in range(m):
                if norms[j] < 1e-3 * c_max:
                    x2[2 * j] = sol[col_free]
                    x2[2 * j + 1] = sol[col_free + 1]
                    col_free += 2
            value2, _ = _on_ray_value(B, B_pinv, radius, e, x2, w)
            if value2 > value:
                value = value2
                for col in range(2 * m):
                    x[col] = x2[col]
        lower[n] = value
        for col in range(2 * m):
            primal[n, col] = x[col]
