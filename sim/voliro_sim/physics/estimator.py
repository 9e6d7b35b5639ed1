"""State estimate as the flight controller sees it with motion capture (VICON in the paper).

Pose from the latency ring (``SimConfig.mocap_latency_s`` old) plus white noise: position
noise in metres per axis, attitude noise as a small random rotation (per-axis angle in deg) on
the right (body frame). Velocity is the delayed true velocity with the estimator's noise; body
rates come from the gyro, without mocap latency. One seeded numpy Generator makes a run
reproducible.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numba as nb
import numpy as np
from voliro_core.types import KinematicState

from voliro_sim.physics.config import SimConfig
from voliro_sim.physics.layout import H_OMEGA, H_POS, H_QUAT, H_VEL, FloatArray


class MocapEstimator:
    """Noisy, delayed origin state from the physics' history ring."""

    def __init__(self, config: SimConfig, rng: np.random.Generator) -> None:
        self._rng = rng
        self._pos_std = config.mocap_position_noise_m
        self._att_std = math.radians(config.mocap_attitude_noise_deg)
        self._vel_std = config.velocity_noise_m_s
        self._gyro_std = config.gyro_noise_rad_s
        self._stds: FloatArray = np.array(
            [self._pos_std, self._att_std, self._vel_std, self._gyro_std]
        )
        self._saved_state: Mapping[str, Any] = {}  # draw_noise's rewind point
        self._drawn = 0

    def estimate(self, hist: FloatArray, newest: int) -> KinematicState:
        """The estimate now; hist[newest] is the current state, the oldest row the delayed one."""
        n = hist.shape[0]
        noise = self._rng.standard_normal(12)
        out = np.empty(13)
        estimate_into(hist, newest, (newest + 1) % n, noise, self._stds, out)
        return KinematicState(
            position_m=out[0:3], velocity_m_s=out[3:6], quat_wxyz=out[6:10],
            angular_velocity_rad_s=out[10:13],
        )

    @property
    def noise_stds(self) -> FloatArray:
        """The stds ``estimate_into`` takes: position (m), attitude (rad), velocity (m/s), gyro
        (rad/s)."""
        return self._stds

    def draw_noise(self, n: int) -> FloatArray:
        """The noise of the next n estimates, (n, 12), the same values n ``estimate`` calls
        would draw (one Generator call fills them in order); ``keep_noise`` then says how many
        were used, so the generator continues exactly after them."""
        self._saved_state = self._rng.bit_generator.state
        self._drawn = n
        return self._rng.standard_normal((n, 12))

    def keep_noise(self, used: int) -> None:
        """Rewind the generator to just after the first ``used`` rows of ``draw_noise``."""
        if used < self._drawn:
            self._rng.bit_generator.state = self._saved_state
            if used > 0:
                self._rng.standard_normal((used, 12))
        self._drawn = 0


@nb.njit(cache=True, fastmath=False)
def estimate_into(hist: FloatArray, newest: int, oldest: int, noise: FloatArray,
                     stds: FloatArray, out: FloatArray) -> None:
    """Delayed pose and velocity plus noise, current gyro rates plus noise (see module doc)."""
    for i in range(3):
        out[i] = hist[oldest, H_POS + i] + stds[0] * noise[i]
        out[3 + i] = hist[oldest, H_VEL + i] + stds[2] * noise[3 + i]
        out[10 + i] = hist[newest, H_OMEGA + i] + stds[3] * noise[9 + i]
    # q * dq with dq = (1, h) for the small rotation h = std/2 * n, then normalised.
    w, x, y, z = (hist[oldest, H_QUAT], hist[oldest, H_QUAT + 1], hist[oldest, H_QUAT + 2],
                  hist[oldest, H_QUAT + 3])
    a, b, c = 0.5 * stds[1] * noise[6], 0.5 * stds[1] * noise[7], 0.5 * stds[1] * noise[8]
    qw = w - x * a - y * b - z * c
    qx = w * a + x + y * c - z * b
    qy = w * b - x * c + y + z * a
    qz = w * c + x * b - y * a + z
    norm = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    if qw < 0.0:
        norm = -norm
    out[6] = qw / norm
    out[7] = qx / norm
    out[8] = qy / norm
    out[9] = qz / norm


def true_state(hist: FloatArray, newest: int) -> KinematicState:
    """The exact current state of the body origin."""
    row = hist[newest]
    return KinematicState(
        position_m=row[H_POS : H_POS + 3].copy(),
        velocity_m_s=row[H_VEL : H_VEL + 3].copy(),
        quat_wxyz=row[H_QUAT : H_QUAT + 4].copy(),
        angular_velocity_rad_s=row[H_OMEGA : H_OMEGA + 3].copy(),
    )
