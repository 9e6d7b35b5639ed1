"""Physics checked against code nobody in the engine wrote: the model's allocation matrix and
scipy's integrator.

- The engine's rotor wrench (compiled step and numpy reference) equals ``VehicleModel.wrench``
  (the paper's A_alpha) for random tilt angles and rotor speeds, extra effects off. A sign
  error in the drag torque, the lever arm or a tilt direction fails it.
- The rotational dynamics equal scipy's ``solve_ivp`` of Euler's equations
  J omega_dot = tau - omega x J omega with q_dot = 1/2 q (0, omega).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from voliro_core.model import VehicleModel
from voliro_core.so3 import quat_mul
from voliro_sim.physics import PhysicsEngine, SimConfig
from voliro_sim.physics.layout import O_WRENCH, X_ALPHA, X_OMEGA, X_QUAT, X_ROTOR

MODEL = VehicleModel.default()
# The paper's A has none of the simulator's extra rotor/arm effects (tests/sim/test_effects.py).
NO_EXTRA_EFFECTS = SimConfig(rotor_gyroscopic=False, arm_reaction_torque=False)


@pytest.mark.parametrize("reference", [False, True])
def test_engine_wrench_equals_the_model_wrench_for_random_states(reference: bool) -> None:
    rng = np.random.default_rng(1301)
    engine = PhysicsEngine(MODEL, NO_EXTRA_EFFECTS, position_m=np.array([0.0, 0.0, 50.0]),
                           use_reference=reference)
    omega_max = np.sqrt(MODEL.params.rotor.max_thrust_n / MODEL.c_f)
    for _ in range(50):
        alpha = rng.uniform(-2.0 * np.pi, 2.0 * np.pi, size=6)
        speeds = rng.uniform(0.0, 0.95 * omega_max, size=12)
        engine.x[X_ALPHA : X_ALPHA + 6] = alpha
        engine.x[X_ROTOR : X_ROTOR + 12] = speeds
        # Commands equal to the state: the rotor and servo steps leave them where they are.
        engine.command(alpha, speeds, armed=True)
        engine.advance(1)
        np.testing.assert_allclose(engine.x[X_ALPHA : X_ALPHA + 6], alpha, rtol=0, atol=0)
        expected = MODEL.wrench(alpha, speeds**2)
        np.testing.assert_allclose(engine.out[O_WRENCH : O_WRENCH + 6], expected,
                                   rtol=1e-12, atol=1e-9)


def _euler_rhs(J: np.ndarray, torque: np.ndarray):  # type: ignore[no-untyped-def]
    J_inv = np.linalg.inv(J)

    def rhs(_t: float, y: np.ndarray) -> np.ndarray:
        q, w = y[:4], y[4:]
        dq = 0.5 * quat_mul(q, np.concatenate([[0.0], w]))
        dw = J_inv @ (torque - np.cross(w, J @ w))
        return np.concatenate([dq, dw])

    return rhs


@pytest.mark.parametrize("reference", [False, True])
def test_rotation_matches_scipy_integration_of_eulers_equations(reference: bool) -> None:
    """Tumbling free body (disarmed, high above ground) under a constant body torque."""
    torque = np.array([0.3, -0.2, 0.15])
    omega0 = np.array([2.0, -1.0, 4.0])  # about all axes: the gyroscopic coupling matters
    engine = PhysicsEngine(MODEL, SimConfig(), position_m=np.array([0.0, 0.0, 1000.0]),
                           use_reference=reference)
    engine.x[X_OMEGA : X_OMEGA + 3] = omega0
    engine.set_disturbance(np.zeros(3), np.zeros(3), torque)
    engine.command(np.zeros(6), np.zeros(12), armed=False)
    duration = 2.0
    engine.advance(round(duration / SimConfig().dt_s))
    y0 = np.concatenate([[1.0, 0.0, 0.0, 0.0], omega0])
    sol = solve_ivp(_euler_rhs(MODEL.inertia_kg_m2, torque), (0.0, duration), y0,
                    method="DOP853", rtol=1e-12, atol=1e-12)
    q_ref, w_ref = sol.y[:4, -1], sol.y[4:, -1]
    q_ref = q_ref / np.linalg.norm(q_ref)
    q = engine.x[X_QUAT : X_QUAT + 4]
    # RK4 at 1 kHz: global error ~ (dt omega)^4 x omega t, far below these tolerances; a wrong
    # sign of omega x J omega or of the quaternion product is off by O(1).
    np.testing.assert_allclose(engine.x[X_OMEGA : X_OMEGA + 3], w_ref, atol=1e-8)
    assert min(np.linalg.norm(q - q_ref), np.linalg.norm(q + q_ref)) < 1e-8
