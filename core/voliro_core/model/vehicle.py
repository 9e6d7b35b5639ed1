"""VoliroX geometry: the paper's allocation matrix A, A_alpha(alpha), wrench and power.

Frames (docs/conventions.md): body FLU with z_b along the untilted rotor axes. Arm i has
axis a_i = [cos gamma_i, sin gamma_i, 0], rotors at p_i = l_x a_i (the upper/lower offset is
neglected, as in the paper [N]). Both rotors of arm i thrust along

    t_i(alpha_i) = sin(alpha_i) (a_i x z_b) + cos(alpha_i) z_b,

and rotor j adds force c_f Omega_j t_i and torque p_i x (c_f Omega_j t_i) - s_j c_d c_f Omega_j t_i.

Indexing, defined once here (the paper mixes 0- and 1-based counting, NOTES.md typo 3):
    rotors j = 0..11, j = 0..5 the upper rotors of arms 0..5, j = 6..11 the lower ones;
    ARM_OF_ROTOR[j] = j % 6;
    u[2j]   = sin(alpha_arm(j)) Omega_j      (U_SIN = u[0::2])
    u[2j+1] = cos(alpha_arm(j)) Omega_j      (U_COS = u[1::2]).
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from voliro_core.model.params import DEFAULT_CONFIG_PATH, VehicleParams

FloatArray = NDArray[np.float64]

N_ARMS = 6
N_ROTORS = 12
ARM_OF_ROTOR: NDArray[np.int64] = np.arange(N_ROTORS, dtype=np.int64) % N_ARMS
Z_B: FloatArray = np.array([0.0, 0.0, 1.0])


def u_from(alpha: ArrayLike, omega_sq: ArrayLike) -> FloatArray:
    """The paper's u (24,) from tilt angles alpha (6,) and squared rotor speeds Omega (12,)."""
    a = np.asarray(alpha, dtype=np.float64)[ARM_OF_ROTOR]
    om = np.asarray(omega_sq, dtype=np.float64)
    u = np.empty(2 * N_ROTORS)
    u[0::2] = np.sin(a) * om
    u[1::2] = np.cos(a) * om
    return u


class VehicleModel:
    """The vehicle's static model: geometry, allocation matrices, thrust limits, power curve."""

    def __init__(self, params: VehicleParams) -> None:
        self.params = params
        g = params.geometry
        self.gamma_rad: FloatArray = np.deg2rad(np.asarray(g.arm_angles_deg, dtype=np.float64))
        self.arm_length_m = g.arm_length_m
        self.arm_axes: FloatArray = np.stack(
            [np.cos(self.gamma_rad), np.sin(self.gamma_rad), np.zeros(N_ARMS)], axis=1
        )
        # a_i x z_b: the direction a thrust tilts toward for positive alpha_i.
        self.tilt_axes: FloatArray = np.cross(self.arm_axes, Z_B)
        self.arm_positions_m: FloatArray = self.arm_length_m * self.arm_axes
        self.spin: FloatArray = np.asarray(g.spin_directions, dtype=np.float64)
        m = params.mass
        self.mass_kg = m.mass_kg
        self.inertia_kg_m2: FloatArray = np.diag(np.asarray(m.inertia_diag_kg_m2))
        self.com_offset_m: FloatArray = np.asarray(m.com_offset_m, dtype=np.float64)
        self.gravity_m_s2 = m.gravity_m_s2
        r = params.rotor
        self.c_f = r.thrust_coef_n_s2
        self.c_d = r.drag_ratio_m

    # ----------------------------------------------------------------- construction
    @classmethod
    def default(cls) -> VehicleModel:
        """The VoliroX default config shipped with the package."""
        return cls.from_file(DEFAULT_CONFIG_PATH)

    @classmethod
    def from_file(cls, path: str | Path) -> VehicleModel:
        """Load and validate a vehicle TOML; raises ConfigError naming the bad key."""
        return cls(VehicleParams.from_file(path))

    # ----------------------------------------------------------------- allocation
    @cached_property
    def _allocation_matrix(self) -> FloatArray:
        A = np.zeros((6, 2 * N_ROTORS))
        for j in range(N_ROTORS):
            i = ARM_OF_ROTOR[j]
            p, s = self.arm_positions_m[i], self.spin[j]
            for col, direction in ((2 * j, self.tilt_axes[i]), (2 * j + 1, Z_B)):
                A[:3, col] = direction
                A[3:, col] = np.cross(p, direction) - s * self.c_d * direction
        return self.c_f * A

    def allocation_matrix(self) -> FloatArray:
        """The paper's constant 6x24 A with [F_b, tau_b] = A u (u layout: module docstring)."""
        return self._allocation_matrix.copy()

    @cached_property
    def _allocation_pinv(self) -> FloatArray:
        pinv = np.asarray(np.linalg.pinv(self._allocation_matrix), dtype=np.float64)
        return pinv

    def allocation_pinv(self) -> FloatArray:
        """A^+ (24x6), computed once: A is constant and of rank 6."""
        return self._allocation_pinv.copy()

    def thrust_directions(self, alpha: ArrayLike) -> FloatArray:
        """Unit thrust direction t_i(alpha_i) of each arm in the body frame, (6, 3); tilt
        angles (..., 6) give (..., 6, 3)."""
        a = np.asarray(alpha, dtype=np.float64)
        return np.sin(a)[..., None] * self.tilt_axes + np.cos(a)[..., None] * Z_B

    def effectiveness(self, alpha: ArrayLike) -> FloatArray:
        """A_alpha(alpha) (6x12): [F_b, tau_b] = A_alpha(alpha) Omega, Omega = omega^2."""
        a = np.asarray(alpha, dtype=np.float64)[ARM_OF_ROTOR]
        A = self._allocation_matrix
        out: FloatArray = np.sin(a) * A[:, 0::2] + np.cos(a) * A[:, 1::2]
        return out

    def wrench(self, alpha: ArrayLike, omega_sq: ArrayLike) -> FloatArray:
        """Body wrench [F_b, tau_b] (6,) from tilt angles (6,) and squared speeds (12,)."""
        return self.effectiveness(alpha) @ np.asarray(omega_sq, dtype=np.float64)

    # ----------------------------------------------------------------- rotor limits
    @property
    def rotor_full_thrust_n(self) -> float:
        """Thrust of one rotor at 100 % output as the allocation model counts it: half of a
        coaxial pair's measured maximum (the paper's A has no coaxial interference)."""
        return 0.5 * self.params.rotor.coaxial_pair_max_thrust_n

    @property
    def rotor_limit_thrust_n(self) -> float:
        """Per-rotor thrust at the paper's 80 % output limit (20 N per arm -> 10 N per rotor)."""
        return self.params.rotor.limit_fraction * self.rotor_full_thrust_n

    @property
    def omega_sq_limit(self) -> float:
        """Omega = omega^2 at the rotor limit, (rad/s)^2."""
        return self.rotor_limit_thrust_n / self.c_f

    @property
    def omega_sq_full(self) -> float:
        return self.rotor_full_thrust_n / self.c_f

    @property
    def weight_n(self) -> float:
        return self.mass_kg * self.gravity_m_s2

    @property
    def tilt_rate_limit_rad_s(self) -> float:
        return self.params.tilt.rate_limit_rad_s

    # ----------------------------------------------------------------- power
    @cached_property
    def _power_coef(self) -> float:
        """k in P = k f^1.5 (W/N^1.5): ideal induced power over figure of merit and drive
        efficiency, momentum theory for the configured propeller disk."""
        p = self.params.power
        disk_area = math.pi * (0.5 * self.params.rotor.propeller_diameter_m) ** 2
        return 1.0 / (
            p.figure_of_merit
            * p.motor_esc_efficiency
            * math.sqrt(2.0 * p.air_density_kg_m3 * disk_area)
        )

    def rotor_power_w(self, thrust_n: ArrayLike) -> FloatArray:
        """Electrical power of each rotor (W) for its thrust (N), vectorised; 0 N -> idle."""
        f = np.maximum(np.asarray(thrust_n, dtype=np.float64), 0.0)
        return self._power_coef * f**1.5 + self.params.power.idle_power_w

    def ideal_power_w(self, force_n: ArrayLike) -> FloatArray:
        """Least electrical power (W) that produces a net force of magnitude ``force_n`` (N),
        vectorised: all rotors aligned with the force and sharing it equally (the power
        curve is convex, so equal shares are optimal). At the weight this is ``hover_power_w``."""
        f = np.abs(np.asarray(force_n, dtype=np.float64))
        return N_ROTORS * self.rotor_power_w(f / N_ROTORS)

    @property
    def hover_power_w(self) -> float:
        """p_h: best-case (horizontal hover, alpha = 0, 12 equal thrusts) electrical power."""
        return float(self.ideal_power_w(self.weight_n))
