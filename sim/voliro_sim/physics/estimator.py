"""State estimate as the flight controller sees it with motion capture (VICON in the paper).

Pose from the latency ring (``SimConfig.mocap_latency_s`` old) plus white noise: position
noise in metres per axis, attitude noise as a small random rotation (per-axis angle in deg) on
the right (body frame). Velocity is the delayed true velocity with the estimator's noise; body
rates come from the gyro, without mocap latency. One seeded numpy Generator makes a run
reproducible.
"""

from __future__ import annotations

import math

import numpy as np

from voliro_sim.physics.config import SimConfig
from voliro_sim.physics.layout import H_OMEGA, H_POS, H_QUAT, H_VEL, FloatArray
from voliro_sim.so3 import quat_mul, quat_normalize
from voliro_sim.types import KinematicState


class MocapEstimator:
    """Noisy, delayed origin state from the physics' history ring."""

    def __init__(self, config: SimConfig, rng: np.random.Generator) -> None:
        self._rng = rng
        self._pos_std = config.mocap_position_noise_m
        self._att_std = math.radians(config.mocap_attitude_noise_deg)
        self._vel_std = config.velocity_noise_m_s
        self._gyro_std = config.gyro_noise_rad_s

    def estimate(self, hist: FloatArray, newest: int) -> KinematicState:
        """The estimate now; hist[newest] is the current state, the oldest row the delayed one."""
        n = hist.shape[0]
        old = hist[(newest + 1) % n]  # the row written n - 1 steps ago
        now = hist[newest]
        noise = self._rng.standard_normal(12)
        pos = old[H_POS : H_POS + 3] + self._pos_std * noise[0:3]
        vel = old[H_VEL : H_VEL + 3] + self._vel_std * noise[3:6]
        half = 0.5 * self._att_std * noise[6:9]
        dq = np.array([1.0, half[0], half[1], half[2]])
        quat = quat_normalize(quat_mul(old[H_QUAT : H_QUAT + 4], dq))
        if quat[0] < 0.0:
            quat = -quat
        omega = now[H_OMEGA : H_OMEGA + 3] + self._gyro_std * noise[9:12]
        return KinematicState(
            position_m=pos, velocity_m_s=vel, quat_wxyz=quat, angular_velocity_rad_s=omega
        )


def true_state(hist: FloatArray, newest: int) -> KinematicState:
    """The exact current state of the body origin."""
    row = hist[newest]
    return KinematicState(
        position_m=row[H_POS : H_POS + 3].copy(),
        velocity_m_s=row[H_VEL : H_VEL + 3].copy(),
        quat_wxyz=row[H_QUAT : H_QUAT + 4].copy(),
        angular_velocity_rad_s=row[H_OMEGA : H_OMEGA + 3].copy(),
    )
