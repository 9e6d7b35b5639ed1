"""Geometric controller: SO(3) helpers, Lee 2010 errors, the paper's F_d / tau_d, closed loop."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from voliro_core.model import VehicleModel
from voliro_core.model.params import ControllerParams
from voliro_core.so3 import (
    hat,
    quat_from_axis_angle,
    quat_mul,
    quat_normalize,
    quat_to_rot,
    rotation_angle_rad,
    vee,
)
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.control import GeometricController, attitude_error

RNG_SEED = 2010
ERROR_FLOOR = 1e-10  # round-off level of the closed-loop errors


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    return quat_normalize(rng.normal(size=4))


# ------------------------------------------------------------------ SO(3) helpers
def test_hat_is_cross_product_and_vee_inverts_it() -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(hat(a) @ b, np.cross(a, b), atol=1e-12)
        np.testing.assert_allclose(hat(a), -hat(a).T, atol=0)
        np.testing.assert_allclose(vee(hat(a)), a, atol=0)


@pytest.mark.parametrize("theta_deg", [0.0, 10.0, 45.0, 90.0, 135.0, 179.0])
def test_attitude_error_norm_is_sin_theta(theta_deg: float) -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    for _ in range(5):
        R_sp = quat_to_rot(_random_quat(rng))
        axis = rng.normal(size=3)
        R_err = quat_to_rot(quat_from_axis_angle(axis, math.radians(theta_deg)))
        R = R_sp @ R_err
        e_R = attitude_error(R, R_sp)
        assert np.linalg.norm(e_R) == pytest.approx(math.sin(math.radians(theta_deg)), abs=1e-12)
        if theta_deg > 0:
            # Along the rotation axis (body frame), positive for a positive rotation.
            axis_b = axis / np.linalg.norm(axis)
            np.testing.assert_allclose(e_R, math.sin(math.radians(theta_deg)) * axis_b, atol=1e-12)


# ------------------------------------------------------------------ the paper's law
def _steady_rotating_flight(
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A body spinning at constant omega (body) with constant body velocity v_b: the world
    acceleration by central differences of x_dot(t) = R(t) v_b, R(t) = R0 exp(t omega^)."""
    q0, omega, v_b = _random_quat(rng), rng.normal(size=3), rng.normal(size=3)
    h = 1e-5

    def R_at(t: float) -> np.ndarray:
        dq = quat_from_axis_angle(omega, float(np.linalg.norm(omega)) * t)
        return quat_to_rot(quat_mul(q0, dq))

    acc_w = (R_at(h) @ v_b - R_at(-h) @ v_b) / (2.0 * h)
    return q0, omega, v_b, quat_to_rot(q0) @ v_b, acc_w


def test_feedforward_force_is_the_rigid_body_force_of_a_steady_rotating_flight(
    model: VehicleModel,
) -> None:
    """Coriolis term off (the default): with zero errors F_d = m (vdot_b + omega x v_b) +
    m R^T g, the rigid-body force of the flight (vdot_b = 0 here), with the acceleration taken
    from the flight's kinematics, not from the controller's formula."""
    assert model.params.controller.coriolis == "off"
    rng = np.random.default_rng(RNG_SEED + 2)
    controller = GeometricController(model)
    assert not controller.include_coriolis
    m, J = model.mass_kg, model.inertia_kg_m2
    g_w = np.array([0.0, 0.0, model.gravity_m_s2])
    for _ in range(10):
        q, omega, v_b, v_w, acc_w = _steady_rotating_flight(rng)
        R = quat_to_rot(q)
        state = KinematicState(rng.normal(size=3), v_w, q, omega)
        sp = Setpoint(state.position_m.copy(), v_w.copy(), acc_w, q.copy(), omega.copy())
        out = controller.update(state, sp)
        rigid_body_force = m * np.cross(omega, v_b) + m * (R.T @ g_w)
        np.testing.assert_allclose(out.wrench_b[:3], rigid_body_force, rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(out.wrench_b[3:], np.cross(omega, J @ omega), atol=1e-12)
        for err in (out.e_p, out.e_v, out.e_R, out.e_omega):
            np.testing.assert_allclose(err, 0.0, atol=1e-12)


def test_paper_coriolis_switch_counts_omega_cross_v_twice(model: VehicleModel) -> None:
    """coriolis = "paper" reproduces the printed law: twice the rigid body's omega x v_b."""
    paper_model = VehicleModel(
        replace(model.params, controller=replace(model.params.controller, coriolis="paper"))
    )
    paper = GeometricController(paper_model)
    assert paper.include_coriolis
    off = GeometricController(model)
    rng = np.random.default_rng(RNG_SEED + 3)
    for _ in range(5):
        q, omega, v_b, v_w, acc_w = _steady_rotating_flight(rng)
        state = KinematicState(np.zeros(3), v_w, q, omega)
        sp = Setpoint(np.zeros(3), v_w.copy(), acc_w, q.copy(), omega.copy())
        extra = paper.update(state, sp).wrench_b[:3] - off.update(state, sp).wrench_b[:3]
        np.testing.assert_allclose(extra, model.mass_kg * np.cross(omega, v_b), atol=1e-9)


def test_hover_wrench_is_weight_along_z_b(model: VehicleModel) -> None:
    out = GeometricController(model).update(KinematicState(), Setpoint())
    np.testing.assert_allclose(out.wrench_b, [0, 0, model.weight_n, 0, 0, 0], atol=1e-12)


def test_com_offset_adds_counter_torque(model: VehicleModel) -> None:
    controller = GeometricController(model)
    controller.com_offset_m = np.array([0.01, -0.02, 0.0])
    out = controller.update(KinematicState(), Setpoint())
    expected = np.cross(controller.com_offset_m, out.wrench_b[:3])
    np.testing.assert_allclose(out.wrench_b[3:], expected)


def test_errors_and_gains_enter_with_paper_signs(model: VehicleModel) -> None:
    controller = GeometricController(model)
    g = model.params.controller
    state = KinematicState(position_m=np.array([1.0, 0.0, 0.0]), velocity_m_s=np.array([0, 0.5, 0]))
    out = controller.update(state, Setpoint())
    m = model.mass_kg
    np.testing.assert_allclose(
        out.wrench_b[:3], m * np.array([-g.k_p * 1.0, -g.k_v * 0.5, model.gravity_m_s2])
    )
    # Gains are reassignable in flight.
    controller.gains = replace(g, k_p=0.0, k_v=0.0)
    out = controller.update(state, Setpoint())
    np.testing.assert_allclose(out.wrench_b[:3], [0, 0, model.weight_n])
    # Attitude error about x_b: restoring torque -J k_R e_R.
    controller.gains = g
    q = quat_from_axis_angle([1.0, 0.0, 0.0], 0.3)
    out = controller.update(KinematicState(quat_wxyz=q), Setpoint())
    assert out.wrench_b[3] == pytest.approx(-model.inertia_kg_m2[0, 0] * g.k_R * math.sin(0.3))


def test_angular_feedforward_optional_and_off_by_default(model: VehicleModel) -> None:
    sp = Setpoint(angular_acceleration_rad_s2=np.array([0.0, 0.0, 2.0]))
    plain = GeometricController(model).update(KinematicState(), sp)
    np.testing.assert_allclose(plain.wrench_b[3:], 0.0, atol=1e-12)
    ff = GeometricController(model, angular_feedforward=True).update(KinematicState(), sp)
    np.testing.assert_allclose(ff.wrench_b[3:], model.inertia_kg_m2 @ [0.0, 0.0, 2.0])


# ------------------------------------------------------------------ ideal closed loop
def _rigid_body_rk4(
    model: VehicleModel, controller: GeometricController, state: KinematicState,
    sp: Setpoint, dt_s: float, steps: int,
) -> list[tuple[float, float]]:  # fmt: skip
    """Ideal rigid body (no actuator limits: the desired wrench is applied exactly), RK4 with
    the controller evaluated at every stage. Returns (||e_p||, ||e_R||) per step."""
    m, J = model.mass_kg, model.inertia_kg_m2
    J_inv = np.linalg.inv(J)
    g_w = np.array([0.0, 0.0, -model.gravity_m_s2])

    def deriv(x: np.ndarray) -> np.ndarray:
        p, v, q, w = x[0:3], x[3:6], quat_normalize(x[6:10]), x[10:13]
        wrench = controller.update(KinematicState(p, v, q, w), sp).wrench_b
        R = quat_to_rot(q)
        dq = 0.5 * quat_mul(q, np.concatenate([[0.0], w]))
        dw = J_inv @ (wrench[3:] - np.cross(w, J @ w))
        return np.concatenate([v, R @ wrench[:3] / m + g_w, dq, dw])

    x = np.concatenate(
        [state.position_m, state.velocity_m_s, state.quat_wxyz, state.angular_velocity_rad_s]
    )
    history = []
    R_sp = sp.R
    for _ in range(steps):
        k1 = deriv(x)
        k2 = deriv(x + 0.5 * dt_s * k1)
        k3 = deriv(x + 0.5 * dt_s * k2)
        k4 = deriv(x + dt_s * k3)
        x = x + dt_s / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        x[6:10] = quat_normalize(x[6:10])
        history.append(
            (
                float(np.linalg.norm(x[0:3] - sp.position_m)),
                float(np.linalg.norm(attitude_error(quat_to_rot(x[6:10]), R_sp))),
            )
        )
    return history


def test_closed_loop_converges_exponentially_from_90deg_and_1m(model: VehicleModel) -> None:
    dt_s, duration_s = 0.002, 6.0
    sp = Setpoint.hold(np.array([0.0, 0.0, 1.5]), quat_from_axis_angle([0.3, 1.0, 0.2], 0.4))
    q0 = quat_mul(sp.quat_wxyz, quat_from_axis_angle([1.0, -0.5, 0.0], math.radians(90.0)))
    state = KinematicState(position_m=sp.position_m + np.array([0.6, -0.8, 0.0]), quat_wxyz=q0)
    assert rotation_angle_rad(state.R, sp.R) == pytest.approx(math.pi / 2)
    controller = GeometricController(model)  # the paper's law, Coriolis term included
    hist = np.array(_rigid_body_rk4(model, controller, state, sp, dt_s, int(duration_s / dt_s)))
    per_s = int(1.0 / dt_s)
    pos_err, att_err = hist[:, 0], hist[:, 1]
    # Exponential: from 1 s on, each further second shrinks the error by at least 5x.
    for k in range(1, int(duration_s) - 1):
        for err in (pos_err, att_err):
            window_now = err[k * per_s : (k + 1) * per_s].max()
            window_next = err[(k + 1) * per_s : (k + 2) * per_s].max()
            assert window_next < window_now / 5.0 or window_next < ERROR_FLOOR
    assert pos_err[-1] < 1e-5 and att_err[-1] < 1e-5


def test_angular_feedforward_subtracts_omega_cross_omega_sp(model: VehicleModel) -> None:
    """Lee 2010's feed-forward J (R^T R_sp omegadot_sp - omega x R^T R_sp omega_sp), by hand:
    gains 0, R = R_sp = I, omega = x, omega_sp = y -> -omega x omega_sp = -z, and
    omega x J omega = 0 for omega along a principal axis: tau = (0, 0, -J_z)."""
    zero = ControllerParams(k_p=0.0, k_v=0.0, k_R=0.0, k_omega=0.0)
    ctrl = GeometricController(model, zero, angular_feedforward=True)
    est = KinematicState(angular_velocity_rad_s=np.array([1.0, 0.0, 0.0]))
    sp = Setpoint(angular_velocity_rad_s=np.array([0.0, 1.0, 0.0]))
    tau = ctrl.update(est, sp).wrench_b[3:]
    np.testing.assert_allclose(tau, [0.0, 0.0, -model.inertia_kg_m2[2, 2]], atol=1e-12)
