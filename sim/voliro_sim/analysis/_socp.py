"""Compiled per-ray solver of the envelope SOCP (see ``envelope.ray_maximum``).

For each unit ray e (6,): max s s.t. B x = s e, ||x_j|| <= r for the 2-vectors x_j (m blocks).
Dual: s* = min_{y: e.y = 1} r sum_j ||B_j^T y||, y = e + N z with N an orthonormal basis of
e's complement (Householder). Newton's method on the smoothed dual sum_j sqrt(||c_j||^2 + eps^2)
with eps continuation and backtracking; then the certificate (dual value, feasible primal).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba
import numpy as np

_F = TypeVar("_F", bound=Callable[..., Any])

EPS_LEVELS = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
FINAL_EPS_REL = 1e-7


def _njit(fn: _F) -> _F:
    return cast(_F, numba.njit(cache=True, nogil=True)(fn))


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
            up += nrm
            s = radius / math.sqrt(nrm * nrm + eps * eps)
            x[2 * j] = a * s
            x[2 * j + 1] = b * s
        upper[n] = radius * up
        # Wrench of x, its off-ray part, and the least-squares correction onto the ray.
        along = 0.0
        for k in range(6):
            acc = 0.0
            for col in range(2 * m):
                acc += B[k, col] * x[col]
            w[k] = acc
            along += acc * e[k]
        off = 0.0
        for k in range(6):
            w[k] -= along * e[k]
            off += w[k] * w[k]
        residual[n] = math.sqrt(off)
        for col in range(2 * m):
            acc = 0.0
            for k in range(6):
                acc += B_pinv[col, k] * w[k]
            x[col] -= acc
        block = 0.0
        for j in range(m):
            block = max(block, math.sqrt(x[2 * j] ** 2 + x[2 * j + 1] ** 2))
        shrink = 1.0 if block <= radius else radius / block
        lo = 0.0
        for k in range(6):
            acc = 0.0
            for col in range(2 * m):
                acc += B[k, col] * x[col]
            lo += acc * e[k]
        lower[n] = shrink * lo
        for col in range(2 * m):
            primal[n, col] = shrink * x[col]
