"""Flat buffers shared by the compiled physics step and its plain-numpy reference.

The hot loop runs on three float64 vectors so one compiled call advances everything:
``x`` (state), ``cmd`` (actuator commands and disturbances, held over a step) and ``prm``
(constants packed from the vehicle model and SimConfig), plus ``out`` (per-step outputs) and
``hist`` (a ring of past origin states for the estimator's latency). Offsets are module
constants so numba folds them at compile time.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray
from voliro_core.model import N_ARMS, N_ROTORS, VehicleModel

from voliro_sim.physics.config import SimConfig

FloatArray = NDArray[np.float64]

# --- state x ------------------------------------------------------------------------------
X_POS = 0  # (3) centre-of-mass position, world ENU, m
X_VEL = 3  # (3) centre-of-mass velocity, world, m/s
X_QUAT = 6  # (4) attitude wxyz, body FLU -> world
X_OMEGA = 10  # (3) body angular velocity, rad/s
X_ROTOR = 13  # (12) rotor speeds omega_j, rad/s
X_ALPHA = 25  # (6) true tilt angles, rad (continuous)
X_ALPHA_RATE = 31  # (6) tilt rates of the last step, rad/s
X_CHARGE = 37  # battery charge drawn, C
X_ENERGY = 38  # battery energy drawn at the terminals, J
X_LANDED = 39  # 1.0 while resting on the ground
X_CRASHED = 40  # 1.0 after a crash (latched)
X_HIST_IDX = 41  # ring index of the newest hist row
NX = 42

# --- commands cmd -------------------------------------------------------------------------
C_ALPHA = 0  # (6) commanded tilt angles, rad
C_ROTOR = 6  # (12) commanded rotor speeds, rad/s
C_WIND = 18  # (3) wind velocity, world, m/s
C_EXT_F = 21  # (3) external force at the CoM, world, N
C_EXT_T = 24  # (3) external torque, body, N m
C_ARMED = 27  # 1.0 when the ESCs are armed
NCMD = 28

# --- constants prm ------------------------------------------------------------------------
P_DT = 0
P_MASS = 1
P_INERTIA = 2  # (3) principal inertia about the CoM
P_COM = 5  # (3) true CoM in the body frame (model offset + SimConfig.com_error_m)
P_G = 8
P_CF = 9
P_CD = 10
P_ARM_POS = 11  # (18) arm/rotor positions p_i, body, row-major (6, 3)
P_TILT_AX = 29  # (18) a_i x z_b, row-major (6, 3)
P_SPIN = 47  # (12) s_j
P_ROTOR_GAIN = 59  # (12) thrust factor per rotor (coaxial interference on lower rotors)
P_UP = 71  # 1 - exp(-dt / tau_up)
P_DOWN = 72  # 1 - exp(-dt / tau_down)
P_OMEGA_MAX = 73  # physical rotor speed limit (a free rotor's max thrust), rad/s
P_SERVO_GAIN = 74  # 1 - exp(-bandwidth dt)
P_SERVO_STEP = 75  # servo_max_speed * dt, rad
P_AF_ON = 76
P_AF_LOSS = 77
P_AF_COS = 78  # cos of the wake cone half-angle
P_POWER_K = 79  # W / N^1.5
P_POWER_IDLE = 80  # W
P_BAT_CELLS = 81
P_CELL_FULL = 82
P_CELL_EMPTY = 83
P_BAT_R = 84  # ohm, packs in parallel
P_BAT_CAP = 85  # C
P_RHO = 86
P_CDA = 87
P_CRASH_SPEED = 88
P_CRASH_COS = 89  # cos of the crash tilt
P_TORQUE_GAIN = 90  # (12) drag torque per unit of actual thrust (wake-aware lower rotors)
P_ROTOR_INERTIA = 102  # kg m^2 of one rotor about its axis; 0 = no rotor momentum effects
P_ARM_INERTIA = 103  # kg m^2 of one tilting unit about its arm axis; 0 = no reaction torque
P_CABLE_LIM = 104  # cable-winding limit of |alpha|, rad (inf = unlimited)
NPRM = 105

# --- outputs out --------------------------------------------------------------------------
O_THRUST = 0  # (12) N
O_CURRENT = 12  # (12) A
O_POWER = 24  # (12) W
O_BAT_V = 36  # terminal voltage, V
O_BAT_I = 37  # total current, A
O_WRENCH = 38  # (6) rotor wrench about the body origin [F_b, tau_b], body
NOUT = 44

# --- hist rows: the body origin (the point motion capture tracks) -------------------------
H_POS = 0
H_VEL = 3
H_QUAT = 6
H_OMEGA = 10
NH = 13


def coaxial_lower_factor(model: VehicleModel) -> float:
    """Thrust factor of a lower rotor in its upper rotor's wake, from the vehicle config [P]:
    (pair max - free rotor max) / free rotor max = (25 - 13.7) / 13.7 = 0.825 for VoliroX."""
    r = model.params.rotor
    return (r.coaxial_pair_max_thrust_n - r.max_thrust_n) / r.max_thrust_n


def lower_rotor_torque_factor(k: float) -> float:
    """Drag torque of a lower rotor relative to a free rotor at the same speed, for its thrust
    factor k, by momentum theory: the lower rotor works as a climbing rotor in the upper
    rotor's disk inflow v_f (the upper is a free rotor at that speed; 6 cm apart its wake has
    not contracted). With T_l = k T_f its own induced velocity is
    v_l = v_f (-1/2 + sqrt(1/4 + k)), so P_l / P_f = T_l (v_f + v_l) / (T_f v_f)
    = k (1/2 + sqrt(1/4 + k)); at equal speed torque scales with power. 1.27 for k = 0.825:
    the lower rotor makes less thrust but needs more torque (Leishman, Principles of Helicopter
    Aerodynamics, 2nd ed., sec. 3.7: a coaxial's lower rotor has the larger induced power)."""
    return k * (0.5 + math.sqrt(0.25 + k))


def pack_params(model: VehicleModel, config: SimConfig) -> FloatArray:
    """Constants of the physics step from the vehicle model and the simulator settings."""
    p = model.params
    dt = config.dt_s
    prm = np.zeros(NPRM)
    prm[P_DT] = dt
    prm[P_MASS] = model.mass_kg * (1.0 + config.mass_error_fraction)
    prm[P_INERTIA : P_INERTIA + 3] = np.diag(model.inertia_kg_m2)
    prm[P_COM : P_COM + 3] = model.com_offset_m + np.asarray(config.com_error_m)
    prm[P_G] = model.gravity_m_s2
    prm[P_CF] = model.c_f
    prm[P_CD] = model.c_d
    prm[P_ARM_POS : P_ARM_POS + 18] = model.arm_positions_m.reshape(-1)
    prm[P_TILT_AX : P_TILT_AX + 18] = model.tilt_axes.reshape(-1)
    prm[P_SPIN : P_SPIN + 12] = model.spin
    gains = np.ones(N_ROTORS)
    if config.coaxial_interference:
        gains[N_ARMS:] = coaxial_lower_factor(model)
    prm[P_ROTOR_GAIN : P_ROTOR_GAIN + 12] = gains
    torque_gains = np.ones(N_ROTORS)
    if config.coaxial_interference and config.coaxial_wake_torque:
        k = coaxial_lower_factor(model)
        torque_gains[N_ARMS:] = lower_rotor_torque_factor(k) / k  # per unit of reduced thrust
    prm[P_TORQUE_GAIN : P_TORQUE_GAIN + 12] = torque_gains
    prm[P_ROTOR_INERTIA] = p.rotor.rotor_inertia_kg_m2 if config.rotor_gyroscopic else 0.0
    prm[P_ARM_INERTIA] = p.tilt.arm_inertia_kg_m2 if config.arm_reaction_torque else 0.0
    prm[P_CABLE_LIM] = (math.radians(p.tilt.cable_limit_deg) if config.cable_winding_limit
                        else math.inf)
    tau_up, tau_down = p.rotor.time_constant_up_s, p.rotor.time_constant_down_s
    prm[P_UP] = 1.0 - math.exp(-dt / tau_up) if tau_up > 0.0 else 1.0
    prm[P_DOWN] = 1.0 - math.exp(-dt / tau_down) if tau_down > 0.0 else 1.0
    prm[P_OMEGA_MAX] = math.sqrt(p.rotor.max_thrust_n / model.c_f)
    prm[P_SERVO_GAIN] = 1.0 - math.exp(-p.tilt.servo_bandwidth_rad_s * dt)
    prm[P_SERVO_STEP] = p.tilt.servo_max_speed_rad_s * dt
    prm[P_AF_ON] = 1.0 if config.airflow_interference else 0.0
    prm[P_AF_LOSS] = config.airflow_loss_fraction
    prm[P_AF_COS] = math.cos(math.radians(config.airflow_cone_deg))
    idle = float(model.rotor_power_w(0.0))
    prm[P_POWER_K] = float(model.rotor_power_w(1.0)) - idle  # P = k f^1.5 + idle
    prm[P_POWER_IDLE] = idle
    b = p.battery
    prm[P_BAT_CELLS] = b.cells_series
    prm[P_CELL_FULL] = b.cell_full_v
    prm[P_CELL_EMPTY] = b.cell_empty_v
    prm[P_BAT_R] = b.pack_resistance_ohm / b.packs_parallel
    prm[P_BAT_CAP] = b.capacity_mah_per_pack * b.packs_parallel * 3.6  # mAh -> C
    prm[P_RHO] = p.power.air_density_kg_m3
    prm[P_CDA] = config.drag_area_m2
    prm[P_CRASH_SPEED] = config.crash_speed_m_s
    prm[P_CRASH_COS] = math.cos(math.radians(config.crash_tilt_deg))
    return prm


def initial_state(position_m: FloatArray | None = None) -> FloatArray:
    """At rest, level, rotors stopped, arms at 0, full battery; on the ground by default."""
    x = np.zeros(NX)
    if position_m is not None:
        x[X_POS : X_POS + 3] = position_m
    x[X_QUAT] = 1.0
    x[X_LANDED] = 1.0 if x[X_POS + 2] <= 0.0 else 0.0
    return x


def history_length(config: SimConfig) -> int:
    """Rows of the latency ring: the newest row plus one per step of latency."""
    return round(config.mocap_latency_s * config.physics_rate_hz) + 1

