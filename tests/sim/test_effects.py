"""The simulator's extra physical effects, each against a hand calculation and switchable.

Each test compares one step with the effect on and off from the same state, so the difference
is the effect alone; compiled step and numpy reference both.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.model import VehicleModel
from voliro_sim.physics import PhysicsEngine, SimConfig
from voliro_sim.physics.layout import (
    O_THRUST,
    O_WRENCH,
    X_ALPHA,
    X_ALPHA_RATE,
    X_OMEGA,
    X_ROTOR,
    coaxial_lower_factor,
    lower_rotor_torque_factor,
)

MODEL = VehicleModel.default()
OFF = SimConfig(rotor_gyroscopic=False, arm_reaction_torque=False, cable_winding_limit=False)
REFERENCE = [False, True]


def _engine(cfg: SimConfig, reference: bool) -> PhysicsEngine:
    return PhysicsEngine(MODEL, cfg, position_m=np.array([0.0, 0.0, 100.0]),
                         use_reference=reference)


def _torque_after_one_step(cfg: SimConfig, reference: bool, speeds: np.ndarray,
                           omega_b: np.ndarray, alpha_cmd: np.ndarray | None = None,
                           ) -> np.ndarray:
    e = _engine(cfg, reference)
    e.x[X_ROTOR : X_ROTOR + 12] = speeds
    e.x[X_OMEGA : X_OMEGA + 3] = omega_b
    e.command(np.zeros(6) if alpha_cmd is None else alpha_cmd, speeds, armed=True)
    e.advance(1)
    return e.out[O_WRENCH + 3 : O_WRENCH + 6].copy()


@pytest.mark.parametrize("reference", REFERENCE)
def test_rotor_gyroscopic_moment(reference: bool) -> None:
    """Arms at 0: h = I_r sum_j s_j omega_j z_b = 6 I_r (w_up - w_low) z_b; omega_b = (1, 0, 0)
    gives -omega x h = (0, +h, 0)."""
    speeds = np.r_[np.full(6, 1000.0), np.full(6, 500.0)]
    omega_b = np.array([1.0, 0.0, 0.0])
    diff = (_torque_after_one_step(SimConfig(arm_reaction_torque=False), reference, speeds,
                                   omega_b)
            - _torque_after_one_step(OFF, reference, speeds, omega_b))
    h = 6.0 * MODEL.params.rotor.rotor_inertia_kg_m2 * (1000.0 - 500.0)
    np.testing.assert_allclose(diff, [0.0, h, 0.0], atol=1e-12)


@pytest.mark.parametrize("reference", REFERENCE)
def test_rotor_spin_up_reaction_torque(reference: bool) -> None:
    """Upper rotors (s = +1) spun up from 500 rad/s toward 1000: the body gets
    -I_r s omegadot z_b per rotor, omegadot = (1000 - 500) (1 - exp(-dt / tau_up)) / dt."""
    cfg_on, cfg_off = SimConfig(arm_reaction_torque=False), OFF
    results = []
    for cfg in (cfg_on, cfg_off):
        e = _engine(cfg, reference)
        e.x[X_ROTOR : X_ROTOR + 12] = 500.0
        e.command(np.zeros(6), np.r_[np.full(6, 1000.0), np.full(6, 500.0)], armed=True)
        e.advance(1)
        results.append(e.out[O_WRENCH + 5])
    dt, tau = SimConfig().dt_s, MODEL.params.rotor.time_constant_up_s
    omega_dot = 500.0 * (1.0 - math.exp(-dt / tau)) / dt
    i_r = MODEL.params.rotor.rotor_inertia_kg_m2
    assert results[0] - results[1] == pytest.approx(-6.0 * i_r * omega_dot, rel=1e-9)


@pytest.mark.parametrize("reference", REFERENCE)
def test_arm_reaction_torque(reference: bool) -> None:
    """Arm 1 (along x_b) starts tilting from rest: alphaddot = rate / dt with the servo's
    first step rate = min(gain x step, max speed); the body gets -I_arm alphaddot x_b."""
    alpha_cmd = np.array([1.0, 0, 0, 0, 0, 0])
    zeros = np.zeros(12)
    on = SimConfig(rotor_gyroscopic=False)
    diff = (_torque_after_one_step(on, reference, zeros, np.zeros(3), alpha_cmd)
            - _torque_after_one_step(OFF, reference, zeros, np.zeros(3), alpha_cmd))
    dt = SimConfig().dt_s
    tilt = MODEL.params.tilt
    step = min(1.0 * (1.0 - math.exp(-tilt.servo_bandwidth_rad_s * dt)),
               tilt.servo_max_speed_rad_s * dt)
    expected = -tilt.arm_inertia_kg_m2 * (step / dt) / dt
    np.testing.assert_allclose(diff, [expected, 0.0, 0.0], atol=1e-12)


@pytest.mark.parametrize("reference", REFERENCE)
def test_lower_rotor_drag_torque_follows_momentum_theory(reference: bool) -> None:
    """Coaxial wake on: a lower rotor's drag torque is c_d c_f w^2 k (1/2 + sqrt(1/4 + k))
    (k = 0.825 -> 1.268 x a free rotor's), not c_d times its reduced thrust."""
    k = coaxial_lower_factor(MODEL)
    assert lower_rotor_torque_factor(k) == pytest.approx(k * (0.5 + math.sqrt(0.25 + k)))
    assert lower_rotor_torque_factor(k) == pytest.approx(1.268, abs=1e-3)
    speeds = np.r_[np.zeros(6), np.full(6, 900.0)]  # lower rotors only, arms at 0
    torques = []
    for wake in (True, False):
        cfg = SimConfig(coaxial_interference=True, coaxial_wake_torque=wake,
                        rotor_gyroscopic=False, arm_reaction_torque=False)
        e = _engine(cfg, reference)
        e.x[X_ROTOR : X_ROTOR + 12] = speeds
        e.command(np.zeros(6), speeds, armed=True)
        e.advance(1)
        assert e.out[O_THRUST + 6] == pytest.approx(k * MODEL.c_f * 900.0**2)
        torques.append(e.out[O_WRENCH + 5])
    free = 6.0 * MODEL.c_d * MODEL.c_f * 900.0**2  # s = -1: +c_d thrust along z_b
    assert torques[0] == pytest.approx(lower_rotor_torque_factor(k) * free, rel=1e-12)
    assert torques[1] == pytest.approx(k * free, rel=1e-12)


@pytest.mark.parametrize("reference", REFERENCE)
def test_cable_winding_limit_stops_the_arm(reference: bool) -> None:
    limit = math.radians(MODEL.params.tilt.cable_limit_deg)
    for cfg, end in ((SimConfig(), limit), (OFF, limit + 0.5)):
        e = _engine(cfg, reference)
        e.x[X_ALPHA] = limit - 0.2
        e.command(np.array([limit + 0.5, 0, 0, 0, 0, 0]), np.zeros(12), armed=False)
        e.advance(2000)
        assert e.x[X_ALPHA] == pytest.approx(end, abs=1e-9)
        assert e.x[X_ALPHA_RATE] == pytest.approx(0.0, abs=1e-6)
