"""Allocation: the paper's allocator with singularity handling, the plain pseudo-inverse, DLS."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from voliro_core.allocation import (
    TILT_BIAS_SIGNS,
    DampedLeastSquaresAllocator,
    PseudoInverseAllocator,
    SingularityHandlingAllocator,
    allocate_steady,
    arm_axis_angles_rad,
    effectiveness_batch,
    k_alpha_multiplier,
    k_t_multiplier,
    rank_loss_angle_rad,
)
from voliro_core.allocation.result import Allocator
from voliro_core.model import VehicleModel

DT_S = 1.0 / 250.0  # the control rate of the flight loop
RNG_SEED = 7
# Torque the paper's projection cannot reproduce: upper and lower rotors of an arm get
# (slightly) different (sin, cos) pairs from A^+ (their drag terms differ), one tilt per arm.
PROJECTION_TORQUE_TOL_NM = 1e-2


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def _settle(
    allocator: Allocator, wrench: np.ndarray, alpha0: np.ndarray, steps: int = 600
) -> tuple[np.ndarray, np.ndarray]:
    alpha = alpha0
    for _ in range(steps):
        res = allocator.allocate(wrench, alpha, DT_S)
        alpha = res.alpha_rad
    return res.alpha_rad, res.omega_sq


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# ------------------------------------------------------------------ hover and feasibility
def test_plain_hover_allocates_zero_tilt_and_equal_thrusts(model: VehicleModel) -> None:
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    res = PseudoInverseAllocator(model).allocate(hover, np.zeros(6), DT_S)
    np.testing.assert_allclose(res.alpha_rad, 0.0, atol=1e-12)
    np.testing.assert_allclose(res.omega_sq * model.c_f, model.weight_n / 12, rtol=1e-10)
    np.testing.assert_allclose(model.wrench(res.alpha_rad, res.omega_sq), hover, atol=1e-9)


def test_handled_hover_biases_alternate_arms_by_c_t(model: VehicleModel) -> None:
    """Hover is the rank-4 case (phi = 0, k_t = 1): arm k gets b_k c_t, b = (-1)^(k+1)."""
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    alpha, omega_sq = _settle(SingularityHandlingAllocator(model), hover, np.zeros(6))
    c_t = math.radians(model.params.singularity.c_t_deg)
    np.testing.assert_allclose(alpha, TILT_BIAS_SIGNS * c_t, atol=1e-12)
    np.testing.assert_array_equal(TILT_BIAS_SIGNS, [-1, 1, -1, 1, -1, 1])
    wrench = model.wrench(alpha, omega_sq)
    # The alternating bias cancels in force and torque; z force drops by cos^2(c_t).
    np.testing.assert_allclose(wrench[[0, 1, 3, 4, 5]], 0.0, atol=1e-9)
    assert wrench[2] == pytest.approx(model.weight_n * math.cos(c_t) ** 2)


@pytest.mark.parametrize("cls", [SingularityHandlingAllocator, PseudoInverseAllocator])
def test_random_feasible_wrenches_reproduced_at_steady_state(
    model: VehicleModel, cls: type[PseudoInverseAllocator]
) -> None:
    rng = np.random.default_rng(RNG_SEED)
    allocator = cls(model)
    checked = 0
    while checked < 25:
        alpha = rng.uniform(-1.2, 1.2, 6)
        omega_sq = rng.uniform(0.2, 0.6, 12) * model.omega_sq_limit
        wrench = model.wrench(alpha, omega_sq)
        f = wrench[:3]
        # The handled allocator deliberately changes the tilt near singular directions.
        if cls is SingularityHandlingAllocator and (
            rank_loss_angle_rad(f) < math.radians(model.params.singularity.phi_t_deg)
            or np.min(arm_axis_angles_rad(f, model.arm_axes))
            < math.radians(model.params.singularity.phi_d_deg)
        ):
            continue
        a_ss, om_ss = _settle(allocator, wrench, np.zeros(6))
        achieved = model.wrench(a_ss, om_ss)
        np.testing.assert_allclose(achieved[:3], wrench[:3], atol=1e-6)
        np.testing.assert_allclose(achieved[3:], wrench[3:], atol=PROJECTION_TORQUE_TOL_NM)
        checked += 1


def test_static_allocation_equals_settled_dynamic_one(model: VehicleModel) -> None:
    rng = np.random.default_rng(RNG_SEED + 1)
    wrenches = np.concatenate([rng.normal(0, 20, (8, 3)), rng.normal(0, 1, (8, 3))], axis=1)
    static = allocate_steady(model, wrenches, model.params.singularity)
    for w, a_static, om_static in zip(wrenches, static.alpha_rad, static.omega_sq, strict=True):
        alloc = SingularityHandlingAllocator(model)
        alloc.omega_sq_max = 1e12  # no clamp, like the static map
        alpha, omega_sq = _settle(alloc, w, np.zeros(6), steps=1500)
        # Frozen arms (k_alpha = 1) unwind to 0 instead of reaching the target.
        res = alloc.allocate(w, alpha, DT_S)
        free = res.k_alpha == 0.0
        np.testing.assert_allclose(
            np.angle(np.exp(1j * (alpha[free] - a_static[free]))), 0.0, atol=1e-9
        )
        if free.all():
            np.testing.assert_allclose(omega_sq, om_static, rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize(
    "cls", [SingularityHandlingAllocator, PseudoInverseAllocator, DampedLeastSquaresAllocator]
)
def test_omega_never_negative_and_clamped(model: VehicleModel, cls: type) -> None:
    rng = np.random.default_rng(RNG_SEED + 2)
    allocator = cls(model)
    alpha = np.zeros(6)
    for _ in range(400):
        wrench = np.concatenate([rng.normal(0, 80, 3), rng.normal(0, 15, 3)])
        alpha_prev = alpha if rng.random() < 0.5 else rng.uniform(-10, 10, 6)
        res = allocator.allocate(wrench, alpha_prev, DT_S)
        assert np.all(res.omega_sq >= 0.0)
        assert np.all(res.omega_sq <= allocator.omega_sq_max * (1 + 1e-12))
        alpha = res.alpha_rad
    # A downward force needs inverted thrust on every rotor at alpha = 0: all Omega are 0.
    res = PseudoInverseAllocator(model).allocate(
        np.array([0.0, 0.0, -model.weight_n, 0.0, 0.0, 0.0]), np.zeros(6), DT_S
    )
    np.testing.assert_array_equal(res.omega_sq, 0.0)


# ------------------------------------------------------------------ multipliers
def test_k_t_formula_at_and_between_thresholds(model: VehicleModel) -> None:
    phi_t = math.radians(model.params.singularity.phi_t_deg)
    phis = np.array([0.0, 0.25 * phi_t, 0.5 * phi_t, 0.999 * phi_t, phi_t, 2.0 * phi_t])
    expected = [1.0, 0.5625, 0.25, (1 - 0.999) ** 2, 0.0, 0.0]
    np.testing.assert_allclose(k_t_multiplier(phis, phi_t), expected, atol=1e-12)
    allocator = SingularityHandlingAllocator(model)
    for phi, k in zip(phis, expected, strict=True):
        # Tilt a z_b-axis force by phi (toward y, between arms) and a z_b-plane force by phi.
        near_axis = np.array([0.0, math.sin(phi), math.cos(phi)])
        near_plane = np.array([math.cos(phi) * 0.5, math.cos(phi) * math.sqrt(0.75), math.sin(phi)])
        for f in (near_axis, near_plane):
            res = allocator.allocate(np.concatenate([30.0 * f, np.zeros(3)]), np.zeros(6), DT_S)
            assert res.k_t == pytest.approx(k, abs=1e-9)


def test_k_alpha_formula_at_and_between_thresholds(model: VehicleModel) -> None:
    s = model.params.singularity
    phi_0, phi_d = math.radians(s.phi_0_deg), math.radians(s.phi_d_deg)
    mid = 0.5 * (phi_0 + phi_d)
    etas = np.array([0.0, 0.5 * phi_0, phi_0, mid, phi_d, 1.5 * phi_d])
    expected = [1.0, 1.0, 1.0, 0.25, 0.0, 0.0]
    np.testing.assert_allclose(k_alpha_multiplier(etas, phi_0, phi_d), expected, atol=1e-12)
    allocator = SingularityHandlingAllocator(model)
    for arm in range(6):
        axis = model.arm_axes[arm]
        for eta, k in zip(etas, expected, strict=True):
            f = math.cos(eta) * axis + math.sin(eta) * np.array([0.0, 0.0, 1.0])
            res = allocator.allocate(np.concatenate([30.0 * f, np.zeros(3)]), np.zeros(6), DT_S)
            assert res.k_alpha[arm] == pytest.approx(k, abs=1e-9)
            # The opposite arm lies on the same line (eta is to the line, not the ray).
            assert res.k_alpha[(arm + 3) % 6] == pytest.approx(k, abs=1e-9)


def test_plain_allocator_reports_no_multipliers(model: VehicleModel) -> None:
    res = PseudoInverseAllocator(model).allocate(
        np.array([30.0, 0.0, 0.0, 0.0, 0.0, 0.0]), np.zeros(6), DT_S
    )
    assert res.k_t == 0.0
    np.testing.assert_array_equal(res.k_alpha, 0.0)


def test_arm_axis_force_freezes_arm_and_unwinds_toward_zero(model: VehicleModel) -> None:
    allocator = SingularityHandlingAllocator(model)
    omega_u = model.params.singularity.omega_u_rad_s
    wrench = np.array([40.0, 0.0, 0.0, 0.0, 0.0, 0.0])  # along arm 0 (and arm 3)
    alpha_prev = np.array([2.0, 0.0, 0.0, -0.5, 0.0, 0.0])
    res = allocator.allocate(wrench, alpha_prev, DT_S)
    assert res.k_alpha[0] == 1.0 and res.k_alpha[3] == 1.0
    # The unwinding rate omega_u is itself subject to the tilt-rate limit.
    unwind_step = min(omega_u, model.tilt_rate_limit_rad_s) * DT_S
    assert res.alpha_rad[0] == pytest.approx(2.0 - unwind_step)
    assert res.alpha_rad[3] == pytest.approx(-0.5 + unwind_step)
    # Unwinding ends at 0 and stays there (no chatter), even with k_t = 1 in the z_b-plane.
    alpha = alpha_prev
    for _ in range(500):
        res = allocator.allocate(wrench, alpha, DT_S)
        alpha = res.alpha_rad
    assert res.k_t == pytest.approx(1.0)
    assert alpha[0] == 0.0 and alpha[3] == 0.0


def test_tilt_moves_by_shortest_angle_and_stays_continuous(model: VehicleModel) -> None:
    allocator = PseudoInverseAllocator(model)
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    start = np.full(6, 2.0 * math.pi + 0.3)  # one full turn wound up
    res = allocator.allocate(hover, start, DT_S)
    step = model.tilt_rate_limit_rad_s * DT_S
    np.testing.assert_allclose(res.alpha_rad, start - step)  # toward 2 pi, not toward 0
    alpha, _ = _settle(allocator, hover, start)
    np.testing.assert_allclose(alpha, 2.0 * math.pi, atol=1e-12)


def test_runtime_parameter_changes_take_effect(model: VehicleModel) -> None:
    allocator = SingularityHandlingAllocator(model)
    lateral = np.array([0.0, 30.0, 30.0, 0.0, 0.0, 0.0])
    res = allocator.allocate(lateral, np.zeros(6), DT_S)
    np.testing.assert_allclose(np.abs(res.alpha_rad).max(), 4.0 * DT_S)
    allocator.tilt_rate_limit_rad_s = 1.0
    res = allocator.allocate(lateral, np.zeros(6), DT_S)
    np.testing.assert_allclose(np.abs(res.alpha_rad).max(), 1.0 * DT_S)
    allocator.omega_sq_max = 0.1 * model.omega_sq_limit
    res = allocator.allocate(lateral, np.zeros(6), DT_S)
    assert res.omega_sq.max() == pytest.approx(0.1 * model.omega_sq_limit)
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])
    allocator.tilt_rate_limit_rad_s = 100.0
    allocator.singularity = replace(model.params.singularity, c_t_deg=0.0)
    alpha = allocator.allocate(hover, np.zeros(6), DT_S).alpha_rad
    np.testing.assert_allclose(alpha, 0.0, atol=1e-12)
    with pytest.raises(ValueError, match="phi_0_deg"):
        allocator.singularity = replace(model.params.singularity, phi_0_deg=30.0)
    with pytest.raises(ValueError, match="tilt_rate_limit_rad_s"):
        allocator.tilt_rate_limit_rad_s = math.nan


@pytest.mark.parametrize(
    "cls", [SingularityHandlingAllocator, PseudoInverseAllocator, DampedLeastSquaresAllocator]
)
def test_bad_inputs_rejected(model: VehicleModel, cls: type) -> None:
    allocator = cls(model)
    with pytest.raises(ValueError, match="not finite"):
        allocator.allocate(np.array([0.0, 0.0, math.nan, 0, 0, 0]), np.zeros(6), DT_S)
    with pytest.raises(ValueError, match="dt_s"):
        allocator.allocate(np.zeros(6), np.zeros(6), 0.0)
    with pytest.raises(ValueError, match="shape"):
        allocator.allocate(np.zeros(5), np.zeros(6), DT_S)


# ------------------------------------------------------------------ sweeps through singularities
def _sweep_directions(kind: str, arm: int, model: VehicleModel, n: int) -> np.ndarray:
    """Unit force directions along a great circle, sampled at n points."""
    t = np.linspace(0.0, 2.0 * math.pi, n)
    z = np.array([0.0, 0.0, 1.0])
    if kind == "z_axis":  # vertical circle between arms 0 and 1, through +z_b and -z_b
        h = _unit(model.arm_axes[0] + model.arm_axes[1])
        return np.cos(t)[:, None] * z + np.sin(t)[:, None] * h
    if kind == "z_plane":  # the z_b-plane, through every arm axis
        return np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)
    # vertical circle through arm `arm`'s axis
    return np.cos(t)[:, None] * model.arm_axes[arm] + np.sin(t)[:, None] * z


SWEEPS = [("z_axis", 0), ("z_plane", 0)] + [("arm_axis", i) for i in range(6)]
SWEEP_RATE_RAD_S = 0.5  # the force direction turns at 0.5 rad/s (slow manoeuvre)
# With the handling, cond(A_alpha) stays finite: ~15 on the singular sets themselves, ~65 typically,
# with transient ridges of up to ~1e4 where the k_t bias cancels an arm's natural tilt or an arm
# swings back after being frozen and unwound near its axis (docs/allocation.md). Without it the
# sweeps reach the numerically singular ~1e16.
COND_BOUND_HANDLED = 2e4
COND_TYPICAL_HANDLED = 70.0


@pytest.mark.parametrize(("kind", "arm"), SWEEPS)
def test_sweep_handled_tilt_continuous_and_condition_bounded(
    model: VehicleModel, kind: str, arm: int
) -> None:
    n = int(2.0 * math.pi / SWEEP_RATE_RAD_S / DT_S)
    dirs = _sweep_directions(kind, arm, model, n)
    magnitude_n = model.weight_n
    handled = SingularityHandlingAllocator(model)
    plain = PseudoInverseAllocator(model)
    # Start settled on the first direction.
    w0 = np.concatenate([magnitude_n * dirs[0], np.zeros(3)])
    a_h, _ = _settle(handled, w0, np.zeros(6))
    a_p, _ = _settle(plain, w0, np.zeros(6))
    max_step = model.tilt_rate_limit_rad_s * DT_S
    cond_h = np.empty(n)
    cond_p = np.empty(n)
    for k, d in enumerate(dirs):
        w = np.concatenate([magnitude_n * d, np.zeros(3)])
        res_h = handled.allocate(w, a_h, DT_S)
        res_p = plain.allocate(w, a_p, DT_S)
        assert np.max(np.abs(res_h.alpha_rad - a_h)) <= max_step * (1 + 1e-12)
        assert np.all(np.isfinite(res_h.alpha_rad))
        a_h, a_p = res_h.alpha_rad, res_p.alpha_rad
        cond_h[k] = np.linalg.cond(model.effectiveness(a_h))
        cond_p[k] = np.linalg.cond(model.effectiveness(a_p))
    assert cond_h.max() < COND_BOUND_HANDLED
    assert np.median(cond_h) < COND_TYPICAL_HANDLED
    # Every sweep crosses the z_b-axis and the z_b-plane: without handling A_alpha goes singular.
    assert cond_p.max() > 1e3 * COND_BOUND_HANDLED


# ------------------------------------------------------------------ damped least squares
def test_dls_converges_to_feasible_wrench(model: VehicleModel) -> None:
    rng = np.random.default_rng(RNG_SEED + 3)
    allocator = DampedLeastSquaresAllocator(model)
    for _ in range(5):
        allocator.reset()
        omega_sq = rng.uniform(0.2, 0.6, 12) * model.omega_sq_limit
        wrench = model.wrench(rng.uniform(-1, 1, 6), omega_sq)
        alpha, omega_sq = _settle(allocator, wrench, np.zeros(6), steps=800)
        np.testing.assert_allclose(model.wrench(alpha, omega_sq), wrench, atol=1e-4)


def test_dls_damping_from_config_and_reassignable(model: VehicleModel) -> None:
    allocator = DampedLeastSquaresAllocator(model)
    assert allocator.damping_fraction == model.params.allocation.dls_damping_fraction
    sigma_min = np.linalg.svd(model.allocation_matrix(), compute_uv=False)[-1]
    assert allocator.damping_n == pytest.approx(
        model.params.allocation.dls_damping_fraction * sigma_min * model.omega_sq_limit
    )
    allocator.damping_fraction = 0.5
    assert DampedLeastSquaresAllocator(model, damping_fraction=0.5).damping_n == pytest.approx(
        allocator.damping_n
    )
    with pytest.raises(ValueError, match="damping_fraction"):
        allocator.damping_fraction = -1.0


def test_kernel_arrays_drive_the_same_step_and_stay_live(model: VehicleModel) -> None:
    """Fused callers (the flight loop) call the compiled step with kernel_arrays()."""
    from voliro_core.allocation import _kernels as kern

    allocator = SingularityHandlingAllocator(model)
    pinv, axes, bias, cfg = allocator.kernel_arrays()
    allocator.tilt_rate_limit_rad_s = 2.0  # must reach the live parameter array
    wrench = np.array([12.0, -5.0, 35.0, 0.3, -0.2, 0.1])
    alpha_prev = np.array([0.1, -0.2, 0.3, 2.0 * math.pi, -0.5, 0.0])
    out = np.empty(kern.OUT_SIZE)
    k_t = kern.paper_step(pinv, axes, bias, cfg, wrench, alpha_prev, alpha_prev, False, DT_S, out)
    res = allocator.allocate(wrench, alpha_prev, DT_S)
    assert k_t == res.k_t
    np.testing.assert_array_equal(out[kern.OUT_ALPHA : kern.OUT_OMEGA], res.alpha_rad)
    np.testing.assert_array_equal(out[kern.OUT_OMEGA : kern.OUT_U], res.omega_sq)
    assert np.max(np.abs(res.alpha_rad - alpha_prev)) <= 2.0 * DT_S * (1 + 1e-12)


def test_a_target_past_the_cable_limit_is_reached_the_other_way_round(
    model: VehicleModel,
) -> None:
    """An arm near the cable's end (tilt.cable_limit_deg) whose shortest way to its target
    would wind past it turns back the long way; a turn further in it takes the shortest."""
    from dataclasses import replace

    params = replace(model.params, tilt=replace(model.params.tilt, cable_limit_deg=710.0))
    allocator = SingularityHandlingAllocator(VehicleModel(params))
    limit = math.radians(710.0)
    hover = np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])  # target alpha = 0 (mod 2 pi)
    step = allocator.tilt_rate_limit_rad_s * DT_S
    near_end = np.full(6, limit - 0.2)  # the nearest target, 720 deg, lies past the end
    res = allocator.allocate(hover, near_end, DT_S)
    np.testing.assert_allclose(res.alpha_rad - near_end, -step)
    inside = near_end - 2.0 * math.pi  # its nearest target, 360 deg, is inside
    res = allocator.allocate(hover, inside, DT_S)
    np.testing.assert_allclose(res.alpha_rad - inside, step)


def test_k_alpha_ramp_starts_at_phi_0_hand_values() -> None:
    """Paper: k_alpha = (1 - (eta - phi_0)/(phi_d - phi_0))^2 between phi_0 and phi_d; at a
    quarter of the band (5 deg + 2.5 deg of 10) that is 0.75^2 = 0.5625."""
    from voliro_core.allocation.singularity import k_alpha_multiplier

    k = k_alpha_multiplier(np.radians([7.5, 12.5]), math.radians(5.0), math.radians(15.0))
    np.testing.assert_allclose(k, [0.5625, 0.0625], rtol=1e-12)


def test_arm_axis_angles_of_a_batch_of_small_forces_hand_values(model: VehicleModel) -> None:
    """eta per row of a (N, 3) batch: 0 along an arm axis, 90 deg along z_b (every arm lies in
    the z_b-plane), 90 deg for a zero force (no direction); forces below 1 N as well."""
    from voliro_core.allocation.singularity import arm_axis_angles_rad

    axes = np.asarray(model.arm_axes)
    batch = np.array([0.3 * axes[0], [0.0, 0.0, 0.4], [0.0, 0.0, 0.0], 7.0 * axes[2]])
    eta = arm_axis_angles_rad(batch, axes)
    assert eta.shape == (4, 6)
    assert not np.any(np.isnan(eta))
    assert eta[0, 0] == pytest.approx(0.0, abs=1e-7)
    np.testing.assert_allclose(eta[1], 0.5 * math.pi, atol=1e-12)
    np.testing.assert_allclose(eta[2], 0.5 * math.pi, atol=0.0)
    assert eta[3, 2] == pytest.approx(0.0, abs=1e-7)
    for row, f in zip(eta, batch, strict=True):
        np.testing.assert_allclose(row, arm_axis_angles_rad(f, axes), atol=1e-15)


# ------------------------------------------------------------------ steady-state map (static.py)
def _hover(model: VehicleModel) -> np.ndarray:
    return np.array([0.0, 0.0, model.weight_n, 0.0, 0.0, 0.0])


def test_steady_allocation_refuses_wrenches_not_of_shape_n_by_6(model: VehicleModel) -> None:
    for bad in (np.zeros((3, 5)), np.zeros((2, 4, 6))):
        with pytest.raises(ValueError, match=r"wrenches must have shape \(N, 6\)"):
            allocate_steady(model, bad)


def test_plain_steady_allocation_hand_values(model: VehicleModel) -> None:
    """Hover: every rotor carries weight / 12; the steady map turns every arm upside down
    (cos alpha = -1) for the same force downward; no wrench, no thrust (Omega = 0, not a
    floor above it); u solves A u = w (A^+ is a right inverse of the rank-6 A); without
    handling k_t is 0 for each of the N wrenches."""
    hover_omega_sq = model.weight_n / 12 / model.c_f
    wrenches = np.stack([_hover(model), -_hover(model), np.zeros(6),
                         [20.0, -10.0, 30.0, 0.5, -0.3, 0.2]])
    s = allocate_steady(model, wrenches)
    np.testing.assert_allclose(s.omega_sq[:2], hover_omega_sq, rtol=1e-10)
    np.testing.assert_allclose(np.cos(s.alpha_rad[1]), -1.0, atol=1e-12)
    np.testing.assert_array_equal(s.omega_sq[2], 0.0)
    np.testing.assert_allclose(s.u @ model.allocation_matrix().T, wrenches, atol=1e-9)
    np.testing.assert_array_equal(s.k_t, np.zeros(4))
    # A rotor clamp below the hover value caps every hover rotor at the clamp.
    clamp = 0.5 * hover_omega_sq
    clamped = allocate_steady(model, wrenches, omega_sq_max=clamp)
    np.testing.assert_array_equal(clamped.omega_sq[0], clamp)
    np.testing.assert_array_equal(clamped.omega_sq[3], np.minimum(s.omega_sq[3], clamp))


def test_handled_steady_allocation_reports_k_t_per_wrench(model: VehicleModel) -> None:
    """k_t = (1 - phi/phi_t)^2 per row: 1 at hover (phi = 0), 0.25 at phi = phi_t / 2, 0 at
    phi = 2 phi_t (phi_t = 10 deg in the VoliroX config)."""
    phi_t = math.radians(model.params.singularity.phi_t_deg)
    forces = [30.0 * np.array([0.0, math.sin(p), math.cos(p)]) for p in (0.0, 0.5 * phi_t,
                                                                         2.0 * phi_t)]
    wrenches = np.concatenate([np.array(forces), np.zeros((3, 3))], axis=1)
    s = allocate_steady(model, wrenches, model.params.singularity)
    np.testing.assert_allclose(s.k_t, [1.0, 0.25, 0.0], atol=1e-12)


def test_singularity_parameters_given_to_the_allocator_replace_the_vehicle_config(
    model: VehicleModel,
) -> None:
    """The constructor's table (public API, also LookAheadAllocator's) wins over the config's:
    with c_t = 0 hover needs no tilt bias (the config's c_t = 10 deg biases alternate arms)."""
    no_bias = replace(model.params.singularity, c_t_deg=0.0)
    allocator = SingularityHandlingAllocator(model, no_bias)
    assert allocator.singularity == no_bias
    alpha, _ = _settle(allocator, _hover(model), np.zeros(6))
    np.testing.assert_allclose(alpha, 0.0, atol=1e-12)


def test_effectiveness_batch_of_float32_angles_is_computed_in_double_precision(
    model: VehicleModel,
) -> None:
    """Angles from a float32 source (ULog stores float32): the batch still evaluates sin and cos
    in float64, row for row model.effectiveness of the same angles (float32 sin/cos would be
    off by ~1e-7 relative)."""
    alpha = np.random.default_rng(RNG_SEED + 4).uniform(-math.pi, math.pi, (5, 6))
    alpha32 = alpha.astype(np.float32)
    batch = effectiveness_batch(model, alpha32)
    assert batch.dtype == np.float64 and batch.shape == (5, 6, 12)
    scale = np.abs(model.allocation_matrix()).max()
    for A, a in zip(batch, alpha32, strict=True):
        np.testing.assert_allclose(A, model.effectiveness(a.astype(np.float64)), rtol=0.0,
                                   atol=1e-14 * scale)
