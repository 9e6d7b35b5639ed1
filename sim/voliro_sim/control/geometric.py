"""The paper's 6-DOF geometric controller (eq. f_d) with the Lee 2010 errors (eq. error).

    F_d   = m (R^T (-k_p e_p - k_v e_v + xddot_sp + g) [+ omega_b x R^T xdot])
    tau_d = J_b (-k_R e_R - k_omega e_omega) + omega_b x J_b omega_b + x_com x F_d

    e_p = x - x_sp,  e_v = xdot - xdot_sp,
    e_R = 1/2 (R_sp^T R - R^T R_sp)^vee,  e_omega = omega_b - R^T R_sp omega_sp.

Frames (docs/conventions.md): world ENU with g = +g z_world inside F_d (the thrust that holds the
vehicle up points along +z), body FLU, R body -> world; omega_sp is in the setpoint's body frame.
F_d, tau_d are in the body frame, ready for the allocator.

Two optional terms:
- ``include_coriolis``: the paper's m omega_b x R^T xdot. Off by default (vehicle config
  ``controller.coriolis = "off"``): the rigid body's m R^T xddot already is
  m (vdot_b + omega_b x v_b), so the printed term counts omega x v twice and acts as a transient
  disturbance m R (omega x v_b). ``coriolis = "paper"`` (or include_coriolis=True) restores the
  paper's law exactly.
- ``angular_feedforward`` (default False; the paper's tau_d has none). When on, tau_d adds
  Lee 2010's J (R^T R_sp omegadot_sp - omega x R^T R_sp omega_sp), which removes the
  steady tracking lag on trajectories with angular acceleration (e.g. the spin-up of the
  cartwheel); without it that lag is left to the k_R, k_omega feedback.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from voliro_core.model import VehicleModel
from voliro_core.model.params import ControllerParams
from voliro_core.types import KinematicState, Setpoint

FloatArray = NDArray[np.float64]


@dataclass
class ControlOutput:
    """Desired body wrench [F_d, tau_d] (6,) and the tracking errors of eq. (error)."""

    wrench_b: FloatArray
    e_p: FloatArray  # world, m
    e_v: FloatArray  # world, m/s
    e_R: FloatArray  # body, dimensionless (||e_R|| = sin(theta) for a rotation theta)
    e_omega: FloatArray  # body, rad/s


def attitude_error(R: FloatArray, R_sp: FloatArray) -> FloatArray:
    """Lee 2010 e_R = 1/2 (R_sp^T R - R^T R_sp)^vee, in the body frame."""
    E = R_sp.T @ R
    # vee of (E - E^T) / 2 without building the skew matrix.
    return 0.5 * np.array([E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1]])


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    # np.cross has a large fixed overhead for 3-vectors; this runs at the control rate.
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


class GeometricController:
    """The paper's F_d / tau_d law. ``gains`` and ``com_offset_m`` are reassignable in flight."""

    def __init__(
        self,
        model: VehicleModel,
        gains: ControllerParams | None = None,
        *,
        include_coriolis: bool | None = None,
        angular_feedforward: bool = False,
    ) -> None:
        self.model = model
        self.gains: ControllerParams = gains if gains is not None else model.params.controller
        self.com_offset_m: FloatArray = np.array(model.com_offset_m, dtype=np.float64)
        self.mass_kg: float = model.mass_kg
        self.inertia_kg_m2: FloatArray = np.array(model.inertia_kg_m2, dtype=np.float64)
        self.include_coriolis = (
            model.params.controller.coriolis == "paper" if include_coriolis is None
            else include_coriolis
        )
        self.angular_feedforward = angular_feedforward
        self._gravity_w: FloatArray = np.array([0.0, 0.0, model.gravity_m_s2])

    def update(self, state: KinematicState, setpoint: Setpoint) -> ControlOutput:
        """Desired body wrench for the (estimated) state and the 6-DOF setpoint."""
        g = self.gains
        R = state.R
        R_sp = setpoint.R
        e_p = state.position_m - setpoint.position_m
        e_v = state.velocity_m_s - setpoint.velocity_m_s
        e_R = attitude_error(R, R_sp)
        omega = np.asarray(state.angular_velocity_rad_s, dtype=np.float64)
        R_rel = R.T @ R_sp  # setpoint body -> body
        omega_sp_b = R_rel @ setpoint.angular_velocity_rad_s
        e_omega = omega - omega_sp_b

        acc_w = -g.k_p * e_p - g.k_v * e_v + setpoint.acceleration_m_s2 + self._gravity_w
        force_b = R.T @ acc_w
        if self.include_coriolis:
            force_b = force_b + _cross(omega, R.T @ state.velocity_m_s)
        force_b = self.mass_kg * force_b

        J = self.inertia_kg_m2
        ang_acc_b = -g.k_R * e_R - g.k_omega * e_omega
        if self.angular_feedforward:
            ang_acc_b = (
                ang_acc_b + R_rel @ setpoint.angular_acceleration_rad_s2 - _cross(omega, omega_sp_b)
            )
        torque_b = J @ ang_acc_b + _cross(omega, J @ omega) + _cross(self.com_offset_m, force_b)

        wrench = np.empty(6)
        wrench[:3] = force_b
        wrench[3:] = torque_b
        return ControlOutput(wrench_b=wrench, e_p=e_p, e_v=e_v, e_R=e_R, e_omega=e_omega)
