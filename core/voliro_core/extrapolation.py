"""A 6-DOF setpoint carried forward by its own derivatives, on rows of 19 floats.

Row layout (``Setpoint.to_row``): position (3), velocity (3), acceleration (3), quaternion
wxyz (4), body angular velocity (3), body angular acceleration (3). ``advance_rows`` carries one
row to several times ahead: position and velocity at constant acceleration, attitude and body
rates at constant body angular acceleration (R' = R hat(omega): the rotation is about the
setpoint's own body axes; exact for a fixed axis, second order otherwise). It is the one
implementation of the extrapolation: ``Setpoint.advanced`` and its halves call it for one time,
the simulator's compiled blocks for every control period of a block at once (its offboard
setpoint), so both give the same bits. Written with scalars, compiled when numba is installed
(``voliro_core.jit``; the plain function otherwise, with the same results).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from voliro_core.jit import njit

FloatArray = NDArray[np.float64]

ROW_SIZE = 19
SMALL_ANGLE_RAD = 1e-12  # below: exp of the rotation vector to first order (unit to 1e-24)


def _advance_rows(row: FloatArray, dts_s: FloatArray, out: FloatArray) -> None:
    for i in range(dts_s.shape[0]):
        dt = dts_s[i]
        for k in range(3):
            v, a = row[3 + k], row[6 + k]
            out[i, k] = row[k] + (v + 0.5 * dt * a) * dt
            out[i, 3 + k] = v + dt * a
            out[i, 6 + k] = a
        r0 = (row[13] + 0.5 * dt * row[16]) * dt
        r1 = (row[14] + 0.5 * dt * row[17]) * dt
        r2 = (row[15] + 0.5 * dt * row[18]) * dt
        angle = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
        if angle < SMALL_ANGLE_RAD:
            dw, dx, dy, dz = 1.0, 0.5 * r0, 0.5 * r1, 0.5 * r2
        else:
            s = math.sin(0.5 * angle) / angle
            dw, dx, dy, dz = math.cos(0.5 * angle), s * r0, s * r1, s * r2
        w, x, y, z = row[9], row[10], row[11], row[12]
        qw = w * dw - x * dx - y * dy - z * dz  # q * dq (so3.quat_mul)
        qx = w * dx + x * dw + y * dz - z * dy
        qy = w * dy - x * dz + y * dw + z * dx
        qz = w * dz + x * dy - y * dx + z * dw
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        out[i, 9], out[i, 10], out[i, 11], out[i, 12] = qw / n, qx / n, qy / n, qz / n
        for k in range(3):
            alpha = row[16 + k]
            out[i, 13 + k] = row[13 + k] + dt * alpha
            out[i, 16 + k] = alpha


advance_rows = njit(_advance_rows)
