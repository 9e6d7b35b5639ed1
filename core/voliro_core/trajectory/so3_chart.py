"""Vectorised SO(3) chart maps used by the orientation spline.

Orientation on segment k is R(t) = R_k Exp(phi(t)) with phi in R^3 a quintic in time. The body
angular velocity of such a curve is omega = J_r(phi) phi_dot, with the right Jacobian of SO(3)

    J_r(phi) = I - a(theta) [phi]x + b(theta) [phi]x^2,   theta = |phi|,
    a = (1 - cos theta) / theta^2,   b = (theta - sin theta) / theta^3

(Chirikjian 2011; Sola et al. 2018, "A micro Lie theory", eq. 143), and its time derivative
gives the angular acceleration (derived below, in `chart_rates`). Every function takes arrays
of shape (..., 3); small angles use Taylor series so nothing divides by zero.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]

# Below this angle the closed forms lose digits to cancellation; the series are exact to
# better than 1e-12 there.
SMALL_ANGLE_RAD = 1e-2


def _dot(a: FloatArray, b: FloatArray) -> FloatArray:
    out: FloatArray = np.einsum("...i,...i->...", a, b)
    return out


def jr_coefficients(
    theta: FloatArray,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """a, b of J_r and a'(theta)/theta, b'(theta)/theta, all (...,)."""
    th = np.asarray(theta, dtype=np.float64)
    small = th < SMALL_ANGLE_RAD
    t = np.where(small, 1.0, th)  # placeholder where the series is used
    t2 = th * th
    s, c = np.sin(t), np.cos(t)
    a = np.where(small, 0.5 - t2 / 24.0 + t2 * t2 / 720.0, (1.0 - c) / t**2)
    b = np.where(small, 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0, (t - s) / t**3)
    ap = np.where(
        small, -1.0 / 12.0 + t2 / 180.0 - t2 * t2 / 6720.0, (t * s - 2.0 * (1.0 - c)) / t**4
    )
    bp = np.where(small, -1.0 / 60.0 + t2 / 1260.0, (3.0 * s - 2.0 * t - t * c) / t**5)
    return a, b, ap, bp


def jr_apply(phi: FloatArray, v: FloatArray) -> FloatArray:
    """J_r(phi) v."""
    a, b, _, _ = jr_coefficients(np.linalg.norm(phi, axis=-1))
    pv = np.cross(phi, v)
    out: FloatArray = v - a[..., None] * pv + b[..., None] * np.cross(phi, pv)
    return out


def jr_inv_apply(phi: FloatArray, v: FloatArray) -> FloatArray:
    """J_r(phi)^-1 v = v + 1/2 phi x v + c phi x (phi x v), c = 1/theta^2 - cot(theta/2)/(2 theta),
    finite up to theta = pi (the shorter arc never exceeds it)."""
    th = np.linalg.norm(phi, axis=-1)
    small = th < SMALL_ANGLE_RAD
    t = np.where(small, 1.0, th)
    t2 = th * th
    c = np.where(
        small,
        1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0,
        1.0 / t**2 - np.cos(0.5 * t) / (np.sin(0.5 * t) * 2.0 * t),
    )
    pv = np.cross(phi, v)
    out: FloatArray = v + 0.5 * pv + c[..., None] * np.cross(phi, pv)
    return out


def chart_rates(
    phi: FloatArray, dphi: FloatArray, ddphi: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Body angular velocity and acceleration of R_k Exp(phi(t)).

    omega     = dphi - a (phi x dphi) + b phi x (phi x dphi)
    omega_dot = ddphi - (a'/theta)(phi.dphi)(phi x dphi) - a (phi x ddphi)
                + (b'/theta)(phi.dphi) phi x (phi x dphi)
                + b [dphi x (phi x dphi) + phi x (phi x ddphi)]
    (theta_dot = phi.dphi / theta; dphi x dphi = 0).
    """
    a, b, ap, bp = jr_coefficients(np.linalg.norm(phi, axis=-1))
    a, b, ap, bp = a[..., None], b[..., None], ap[..., None], bp[..., None]
    pd = np.cross(phi, dphi)
    ppd = np.cross(phi, pd)
    pdd = np.cross(phi, ddphi)
    w: FloatArray = dphi - a * pd + b * ppd
    pdot = _dot(phi, dphi)[..., None]
    wd: FloatArray = (
        ddphi
        - ap * pdot * pd
        - a * pdd
        + bp * pdot * ppd
        + b * (np.cross(dphi, pd) + np.cross(phi, pdd))
    )
    return w, wd


def exp_quat(phi: FloatArray) -> FloatArray:
    """Unit quaternion wxyz (..., 4) of the rotation vector phi (..., 3)."""
    th = np.linalg.norm(phi, axis=-1)
    small = th < SMALL_ANGLE_RAD
    t = np.where(small, 1.0, th)
    k = np.where(small, 0.5 - th * th / 48.0, np.sin(0.5 * t) / t)
    out: FloatArray = np.concatenate([np.cos(0.5 * th)[..., None], k[..., None] * phi], axis=-1)
    return out


def log_quat(q: FloatArray) -> FloatArray:
    """Rotation vector (..., 3) of unit quaternions (..., 4), angle in [0, pi] (w >= 0 taken)."""
    qq = np.where((q[..., :1] < 0.0), -q, q)
    w = np.clip(qq[..., 0], -1.0, 1.0)
    v = qq[..., 1:]
    s = np.linalg.norm(v, axis=-1)
    th = 2.0 * np.arctan2(s, w)
    small = s < 1e-12
    k = np.where(small, 2.0, th / np.where(small, 1.0, s))
    out: FloatArray = k[..., None] * v
    return out


def quat_mul(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton product (..., 4) wxyz, broadcast."""
    w1, x1, y1, z1 = a[..., 0], a[..., 1], a[..., 2], a[..., 3]
    w2, x2, y2, z2 = b[..., 0], b[..., 1], b[..., 2], b[..., 3]
    out: FloatArray = np.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        axis=-1,
    )
    return out


def quat_conj(q: FloatArray) -> FloatArray:
    out: FloatArray = q * np.array([1.0, -1.0, -1.0, -1.0])
    return out


def quat_to_rot_many(q: FloatArray) -> FloatArray:
    """R (N, 3, 3) body -> world of unit quaternions (N, 4) wxyz."""
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    R = np.empty((q.shape[0], 3, 3))
    R[:, 0, 0] = 1 - 2 * (y * y + z * z)
    R[:, 0, 1] = 2 * (x * y - w * z)
    R[:, 0, 2] = 2 * (x * z + w * y)
    R[:, 1, 0] = 2 * (x * y + w * z)
    R[:, 1, 1] = 1 - 2 * (x * x + z * z)
    R[:, 1, 2] = 2 * (y * z - w * x)
    R[:, 2, 0] = 2 * (x * z - w * y)
    R[:, 2, 1] = 2 * (y * z + w * x)
    R[:, 2, 2] = 1 - 2 * (x * x + y * y)
    return R
