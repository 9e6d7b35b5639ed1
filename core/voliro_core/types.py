"""State and setpoint types passed between estimator, controller, trajectories and flight loop.

Frames: world ENU (z up), body FLU; quaternions wxyz body -> world (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from voliro_core.so3 import quat_from_rotvec, quat_mul, quat_to_rot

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

    def _translated(self, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """Position and velocity ``dt_s`` ahead at constant acceleration."""
        v, a = self.velocity_m_s, self.acceleration_m_s2
        return self.position_m + (v + 0.5 * dt_s * a) * dt_s, v + dt_s * a

    def _rotated(self, dt_s: float) -> tuple[FloatArray, FloatArray]:
        """Attitude and body rates ``dt_s`` ahead at constant body angular acceleration."""
        w, alpha = self.angular_velocity_rad_s, self.angular_acceleration_rad_s2
        q = quat_mul(self.quat_wxyz, quat_from_rotvec((w + 0.5 * dt_s * alpha) * dt_s))
        return q / float(np.sqrt(q @ q)), w + dt_s * alpha

    def translation_advanced(self, dt_s: float) -> Setpoint:
        """Position and velocity carried ``dt_s`` forward at constant acceleration; the
        rotational part unchanged."""
        position, velocity = self._translated(dt_s)
        return Setpoint(
            position_m=position,
            velocity_m_s=velocity,
            acceleration_m_s2=self.acceleration_m_s2.copy(),
            quat_wxyz=self.quat_wxyz.copy(),
            angular_velocity_rad_s=self.angular_velocity_rad_s.copy(),
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2.copy(),
        )

    def rotation_advanced(self, dt_s: float) -> Setpoint:
        """Attitude and body rates carried ``dt_s`` forward at constant body angular
        acceleration (R_sp' = R_sp hat(omega_d): the rotation is about the setpoint's own body
        axes); the translational part unchanged. Exact for a fixed rotation axis, second
        order otherwise."""
        quat, rates = self._rotated(dt_s)
        return Setpoint(
            position_m=self.position_m.copy(),
            velocity_m_s=self.velocity_m_s.copy(),
            acceleration_m_s2=self.acceleration_m_s2.copy(),
            quat_wxyz=quat,
            angular_velocity_rad_s=rates,
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2.copy(),
        )

    def advanced(self, dt_s: float) -> Setpoint:
        """The whole setpoint carried ``dt_s`` forward by its own derivatives (both of the
        above in one Setpoint: the flight software advances the offboard setpoint every
        control period)."""
        position, velocity = self._translated(dt_s)
        quat, rates = self._rotated(dt_s)
        return Setpoint(
            position_m=position,
            velocity_m_s=velocity,
            acceleration_m_s2=self.acceleration_m_s2.copy(),
            quat_wxyz=quat,
            angular_velocity_rad_s=rates,
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2.copy(),
        )
