"""State and setpoint types passed between estimator, controller, trajectories and flight loop.

Frames: world ENU (z up), body FLU; quaternions wxyz body -> world (docs/conventions.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from voliro_core.extrapolation import ROW_SIZE, advance_rows
from voliro_core.so3 import quat_to_rot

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

    def to_row(self) -> FloatArray:
        """The 19 floats of ``voliro_core.extrapolation``'s row layout."""
        return np.concatenate([
            self.position_m, self.velocity_m_s, self.acceleration_m_s2, self.quat_wxyz,
            self.angular_velocity_rad_s, self.angular_acceleration_rad_s2,
        ]).astype(np.float64, copy=False)  # fmt: skip

    @classmethod
    def from_row(cls, row: FloatArray) -> Setpoint:
        """A setpoint on (views of) a row of the ``to_row`` layout."""
        return cls(
            position_m=row[0:3], velocity_m_s=row[3:6], acceleration_m_s2=row[6:9],
            quat_wxyz=row[9:13], angular_velocity_rad_s=row[13:16],
            angular_acceleration_rad_s2=row[16:19],
        )  # fmt: skip

    def advanced(self, dt_s: float) -> Setpoint:
        """The whole setpoint carried ``dt_s`` forward by its own derivatives: position and
        velocity at constant acceleration, attitude and body rates at constant body angular
        acceleration (R_sp' = R_sp hat(omega_d): about the setpoint's own body axes; exact for
        a fixed rotation axis, second order otherwise). The flight software advances the
        offboard setpoint to every control period with it (``voliro_core.extrapolation``)."""
        out = np.empty((1, ROW_SIZE))
        advance_rows(self.to_row(), np.array([dt_s], dtype=np.float64), out)
        return Setpoint.from_row(out[0])

    def translation_advanced(self, dt_s: float) -> Setpoint:
        """Position and velocity carried ``dt_s`` forward at constant acceleration; the
        rotational part unchanged."""
        ahead = self.advanced(dt_s)
        return Setpoint(
            position_m=ahead.position_m,
            velocity_m_s=ahead.velocity_m_s,
            acceleration_m_s2=self.acceleration_m_s2.copy(),
            quat_wxyz=self.quat_wxyz.copy(),
            angular_velocity_rad_s=self.angular_velocity_rad_s.copy(),
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2.copy(),
        )

    def rotation_advanced(self, dt_s: float) -> Setpoint:
        """Attitude and body rates carried ``dt_s`` forward at constant body angular
        acceleration (as ``advanced``); the translational part unchanged."""
        ahead = self.advanced(dt_s)
        return Setpoint(
            position_m=self.position_m.copy(),
            velocity_m_s=self.velocity_m_s.copy(),
            acceleration_m_s2=self.acceleration_m_s2.copy(),
            quat_wxyz=ahead.quat_wxyz,
            angular_velocity_rad_s=ahead.angular_velocity_rad_s,
            angular_acceleration_rad_s2=self.angular_acceleration_rad_s2.copy(),
        )
