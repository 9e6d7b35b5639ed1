"""Simulator-only settings: rates, sensor noise, interference switches, disturbances.

Physical properties of the vehicle live in the vehicle TOML (``VehicleModel.params``); what is
here describes the *simulation* (how often to step, how noisy the sensors are, which
unmodelled effects to switch on, the weather). Every default is documented with its reason.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any


class SimConfigError(ValueError):
    """A simulator setting is non-finite or out of its admissible range."""


def _v3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return field(default_factory=lambda: (x, y, z))


@dataclass(frozen=True)
class SimConfig:
    # --- rates -----------------------------------------------------------------------
    # Fixed RK4 step of the rigid body, rotors and servos (issue 3: 1 kHz).
    physics_rate_hz: float = 1000.0
    # Controller + allocation rate, as the PX4 firmware would run them (issue 3: >= 250 Hz).
    # Must divide physics_rate_hz.
    control_rate_hz: float = 250.0

    # --- motion-capture-like state estimate --------------------------------------------
    # VICON-class noise (issue 3 defaults: ~1 mm, 0.1 deg, 5 ms latency).
    mocap_position_noise_m: float = 0.001
    mocap_attitude_noise_deg: float = 0.1
    mocap_latency_s: float = 0.005
    # Velocity as the estimator's filtered mocap derivative: a few mm/s of noise.
    velocity_noise_m_s: float = 0.005
    # Body rates from the flight controller's gyro (no mocap latency): ICM-20602-class noise
    # density ~0.004 deg/s/sqrt(Hz) x sqrt(250 Hz) filtered, rounded up to 0.1 deg/s.
    gyro_noise_rad_s: float = math.radians(0.1)
    # XL430-W250 magnetic encoder: 4096 counts per revolution [D]; measured tilt angles are
    # quantised to this (0 = ideal measurement).
    servo_encoder_counts_per_rev: int = 4096

    # --- unmodelled effects (the controller treats them as unknown disturbances) -------
    # Lower rotor in the upper rotor's wake. Its thrust factor is derived from the vehicle
    # config, (coaxial_pair_max_thrust_n - max_thrust_n) / max_thrust_n = (25 - 13.7) / 13.7
    # = 0.825 for VoliroX [P]: 6 pairs x 25 N = 150 N against 2 x 13.7 N for free rotors.
    coaxial_interference: bool = False
    # Airflow between arms (the paper's cartwheel remark): a rotor group inside the wake cone of
    # another group loses up to airflow_loss_fraction of its thrust. [E] values: a 9 in
    # propeller's contracted wake is ~0.16 m wide at the neighbour's distance (0.375 m), which
    # subtends ~35 deg about the wake axis; the lost fraction is a guess of the right order.
    airflow_interference: bool = False
    airflow_loss_fraction: float = 0.3
    airflow_cone_deg: float = 35.0
    # With coaxial_interference: the lower rotor's drag torque from momentum theory (it needs
    # more torque than a free rotor although it makes less thrust, layout.lower_rotor_torque_
    # factor) instead of falling with its wake-reduced thrust.
    coaxial_wake_torque: bool = True
    # Rotor angular momentum I_r s_j omega_j t_i (vehicle TOML rotor_inertia_kg_m2): the
    # gyroscopic moment -omega x h, the precession moment of tilting spinning rotors and the
    # spin-up reaction torque.
    rotor_gyroscopic: bool = True
    # Reaction of the servos' torque on the body, -I_arm alpha_ddot along the arm axis
    # (vehicle TOML arm_inertia_kg_m2).
    arm_reaction_torque: bool = True
    # The tilt angle stops at +-cable_limit_deg (vehicle TOML): the cable's end.
    cable_winding_limit: bool = True
    # Model errors of the robustness case: the simulated vehicle's mass is (1 + this) times the
    # controller's model mass, and its centre of mass sits com_error_m away from the model's.
    mass_error_fraction: float = 0.0
    com_error_m: tuple[float, float, float] = _v3()

    # --- disturbances -------------------------------------------------------------------
    # Mean wind (world ENU, m/s) and gusts: a first-order Gauss-Markov process per axis with
    # standard deviation wind_gust_std_m_s and correlation time wind_gust_tau_s.
    wind_mean_m_s: tuple[float, float, float] = _v3()
    wind_gust_std_m_s: float = 0.0
    wind_gust_tau_s: float = 2.0
    # Body drag coefficient x reference area (m^2) for the wind force 0.5 rho CdA |v| v:
    # [E] Cd ~1 of the central body and arms seen from the side, ~0.1 m^2 frontal area.
    drag_area_m2: float = 0.1

    # --- contact and crash ----------------------------------------------------------------
    # Touching the ground faster than this, or tilted more than crash_tilt_deg (the arms and
    # propellers would strike), is a crash: the vehicle stays down, motors cut.
    crash_speed_m_s: float = 2.0
    crash_tilt_deg: float = 30.0

    def validated(self) -> SimConfig:
        """Return self after checking every setting; raises SimConfigError naming the field."""
        for f in fields(self):
            value = getattr(self, f.name)
            values = value if isinstance(value, tuple) else (value,)
            for v in values:
                if isinstance(v, bool):
                    continue
                if not isinstance(v, int | float) or not math.isfinite(v):
                    raise SimConfigError(f"SimConfig.{f.name} must be finite, got {value!r}")
        positive = ("physics_rate_hz", "control_rate_hz", "wind_gust_tau_s")
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise SimConfigError(f"SimConfig.{name} must be > 0")
        non_negative = (
            "mocap_position_noise_m", "mocap_attitude_noise_deg", "mocap_latency_s",
            "velocity_noise_m_s", "gyro_noise_rad_s", "servo_encoder_counts_per_rev",
            "wind_gust_std_m_s", "drag_area_m2", "crash_speed_m_s", "crash_tilt_deg",
        )
        for name in non_negative:
            if getattr(self, name) < 0.0:
                raise SimConfigError(f"SimConfig.{name} must be >= 0")
        ratio = self.physics_rate_hz / self.control_rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise SimConfigError(
                "SimConfig.control_rate_hz must divide physics_rate_hz "
                f"({self.physics_rate_hz} / {self.control_rate_hz} is not an integer)"
            )
        if not 0.0 <= self.airflow_loss_fraction <= 1.0:
            raise SimConfigError("SimConfig.airflow_loss_fraction must be in [0, 1]")
        if not 0.0 < self.airflow_cone_deg < 90.0:
            raise SimConfigError("SimConfig.airflow_cone_deg must be in (0, 90)")
        if not -0.5 < self.mass_error_fraction < 1.0:
            raise SimConfigError("SimConfig.mass_error_fraction must be in (-0.5, 1)")
        if self.mocap_latency_s > 0.5:
            raise SimConfigError("SimConfig.mocap_latency_s must be <= 0.5 s")
        return self

    @property
    def dt_s(self) -> float:
        return 1.0 / self.physics_rate_hz

    @property
    def control_divider(self) -> int:
        """Physics steps per control update."""
        return round(self.physics_rate_hz / self.control_rate_hz)

    def with_robustness_case(self) -> SimConfig:
        """The issue's robustness case: coaxial interference, +5 % mass, 1 cm CoM error."""
        return replace(
            self, coaxial_interference=True, mass_error_fraction=0.05, com_error_m=(0.01, 0.0, 0.0)
        )
