"""State and setpoint types passed between estimator, controller, trajectories and flight loop.

Frames: world ENU (z up), body FLU; quaternions wxyz body -> world (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from voliro_sim.so3 import quat_to_rot

FloatArray = NDArray[np.float64]


def _zeros3() -> FloatArray:
    return np.zeros(3)


def _identity_quat() -> FloatArray:
    return np.array([1.0, 0.0, 0.0, 0.0])


@dataclass
class KinematicState:
    """Pose and velocities of the vehicle (true state or its estimate)."""

    position_m: FloatArray = field(default_factory=_zeros3)  # world
    velocity_m_s: FloatArray = field(default_factory=_zeros3)  # world
    quat_wxyz: FloatArray = field(default_factory=_identity_quat)  # body -> world
    angular_velocity_rad_s: FloatArray = field(default_factory=_zeros3)  # body

    @property
    def R(self) -> FloatArray:
        return quat_to_rot(self.quat_wxyz)


@dataclass
class Setpoint:
    """Full 6-DOF setpoint: pose, linear and angular velocity and acceleration.

    Linear quantities in the world frame; angular velocity and acceleration in the setpoint's
    own body frame (the frame of R_sp), as in Lee 2010's omega_d.
    """

    position_m: FloatArray = field(default_factory=_zeros3)
    velocity_m_s: FloatArray = field(default_factory=_zeros3)
    acceleration_m_s2: FloatArray = field(default_factory=_zeros3)
    quat_wxyz: FloatArray = field(default_factory=_identity_quat)
    angular_velocity_rad_s: FloatArray = field(default_factory=_zeros3)
    angular_acceleration_rad_s2: FloatArray = field(default_factory=_zeros3)

    @property
    def R(self) -> FloatArray:
        return quat_to_rot(self.quat_wxyz)

    @classmethod
    def hold(cls, position_m: FloatArray, quat_wxyz: FloatArray) -> Setpoint:
        """Hold a pose at rest."""
        return cls(
            position_m=np.array(position_m, dtype=np.float64),
            quat_wxyz=np.array(quat_wxyz, dtype=np.float64),
        )
