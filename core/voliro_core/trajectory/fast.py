"""Compiled single-sample evaluation of a `Trajectory` (the simulator's 250 Hz playback path).

The same formulas as ``Trajectory.sample_many`` (numpy, vectorised) and ``so3_chart``, written
with scalars so numba compiles them to a few hundred flops with no allocation; tests check the
two agree. ``sample_into`` writes 19 floats: position (3), velocity (3), acceleration (3),
quaternion wxyz (4), angular velocity (3), angular acceleration (3).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from voliro_core.jit import njit as _jit

FloatArray = NDArray[np.float64]
F = TypeVar("F", bound=Callable[..., Any])

SMALL = 1e-2  # so3_chart.SMALL_ANGLE_RAD




def _sample_into_py(
    t_s: float,
    knots: FloatArray,
    pos_coef: FloatArray,
    phi_coef: FloatArray,
    q_chain: FloatArray,
    out: FloatArray,
) -> None:
    n = knots.shape[0]
    T = knots[n - 1]
    rest = t_s < 0.0 or t_s > T
    tc = min(max(t_s, 0.0), T)
    seg = int(np.searchsorted(knots, tc, side="right")) - 1
    seg = min(max(seg, 0), n - 2)
    tau = tc - knots[seg]
    phi = np.empty(3)
    dphi = np.empty(3)
    ddphi = np.empty(3)
    for ax in range(3):
        for which in range(2):
            c = pos_coef if which == 0 else phi_coef
            p = c[seg, 5, ax]
            v = 5.0 * c[seg, 5, ax]
            a = 20.0 * c[seg, 5, ax]
            for i in range(4, -1, -1):
                p = p * tau + c[seg, i, ax]
            for i in range(4, 0, -1):
                v = v * tau + i * c[seg, i, ax]
            for i in range(4, 1, -1):
                a = a * tau + i * (i - 1) * c[seg, i, ax]
            if which == 0:
                out[ax] = p
                out[3 + ax] = 0.0 if rest else v
                out[6 + ax] = 0.0 if rest else a
            else:
                phi[ax] = p
                dphi[ax] = v
                ddphi[ax] = a
    px, py, pz = phi[0], phi[1], phi[2]
    th2 = px * px + py * py + pz * pz
    th = math.sqrt(th2)
    if th < SMALL:
        ca = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
        cb = 1.0 / 6.0 - th2 / 120.0 + th2 * th2 / 5040.0
        cap = -1.0 / 12.0 + th2 / 180.0 - th2 * th2 / 6720.0
        cbp = -1.0 / 60.0 + th2 / 1260.0
        k = 0.5 - th2 / 48.0
    else:
        s, co = math.sin(th), math.cos(th)
        ca = (1.0 - co) / th2
        cb = (th - s) / (th2 * th)
        cap = (th * s - 2.0 * (1.0 - co)) / (th2 * th2)
        cbp = (3.0 * s - 2.0 * th - th * co) / (th2 * th2 * th)
        k = math.sin(0.5 * th) / th
    # e = Exp(phi) as a quaternion, q = q_k * e
    ew, ex, ey, ez = math.cos(0.5 * th), k * px, k * py, k * pz
    w1, x1, y1, z1 = q_chain[seg, 0], q_chain[seg, 1], q_chain[seg, 2], q_chain[seg, 3]
    qw = w1 * ew - x1 * ex - y1 * ey - z1 * ez
    qx = w1 * ex + x1 * ew + y1 * ez - z1 * ey
    qy = w1 * ey - x1 * ez + y1 * ew + z1 * ex
    qz = w1 * ez + x1 * ey - y1 * ex + z1 * ew
    nq = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    out[9] = qw / nq
    out[10] = qx / nq
    out[11] = qy / nq
    out[12] = qz / nq
    if rest:
        for i in range(13, 19):
            out[i] = 0.0
        return
    dx, dy, dz = dphi[0], dphi[1], dphi[2]
    fx, fy, fz = ddphi[0], ddphi[1], ddphi[2]
    # pd = phi x dphi, ppd = phi x pd, pdd = phi x ddphi
    pdx, pdy, pdz = py * dz - pz * dy, pz * dx - px * dz, px * dy - py * dx
    ppx, ppy, ppz = py * pdz - pz * pdy, pz * pdx - px * pdz, px * pdy - py * pdx
    qdx, qdy, qdz = py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx
    # dphi x pd, phi x pdd
    rx, ry, rz = dy * pdz - dz * pdy, dz * pdx - dx * pdz, dx * pdy - dy * pdx
    sx, sy, sz = py * qdz - pz * qdy, pz * qdx - px * qdz, px * qdy - py * qdx
    pdot = px * dx + py * dy + pz * dz
    out[13] = dx - ca * pdx + cb * ppx
    out[14] = dy - ca * pdy + cb * ppy
    out[15] = dz - ca * pdz + cb * ppz
    out[16] = fx - cap * pdot * pdx - ca * qdx + cbp * pdot * ppx + cb * (rx + sx)
    out[17] = fy - cap * pdot * pdy - ca * qdy + cbp * pdot * ppy + cb * (ry + sy)
    out[18] = fz - cap * pdot * pdz - ca * qdz + cbp * pdot * ppz + cb * (rz + sz)


sample_into = _jit(_sample_into_py)


def _sample_many_into_py(
    times: FloatArray,
    knots: FloatArray,
    pos_coef: FloatArray,
    phi_coef: FloatArray,
    q_chain: FloatArray,
    out: FloatArray,
) -> None:
    """sample_into for each of times (N,) into the rows of out (N, 19)."""
    for i in range(times.shape[0]):
        sample_into(times[i], knots, pos_coef, phi_coef, q_chain, out[i])


sample_many_into = _jit(_sample_many_into_py)
