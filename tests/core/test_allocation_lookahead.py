"""The look-ahead allocator: the paper's step without a preview, ahead of it with one.

The sweep scenario is the issue's: the desired force (the vehicle's weight) turns fast in the
x_b-z_b plane, 0.05 rad off it, from the z_b-axis to -z_b, through arm 1's axis (x_b), which
lies in the z_b-plane: both singularities at once. The servo is ideal (rotor speeds projected
onto the command), so what is measured is the allocation alone: the achieved force
A_alpha(alpha) Omega against the desired one.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.allocation import (
    LookAheadAllocator,
    PreviewAllocator,
    SingularityHandlingAllocator,
)
from voliro_core.model import VehicleModel

MODEL = VehicleModel.default()
DT_S = 0.004  # the 250 Hz control period
SWEEP_START_S = 0.1
OFF_PLANE = 0.05  # y_b component of the force direction (unnormalised)


def _force(t_s: float, rate_rad_s: float) -> np.ndarray:
    th = min(max(rate_rad_s * (t_s - SWEEP_START_S), 0.0), math.pi)
    d = np.array([math.sin(th), OFF_PLANE, math.cos(th)])
    return np.r_[MODEL.weight_n * d / np.linalg.norm(d), 0.0, 0.0, 0.0]


def _sweep_force_errors(alloc: SingularityHandlingAllocator, rate_rad_s: float,
                        preview: bool) -> np.ndarray:
    """|achieved - desired force| (N) per step of the sweep, from the settled start."""
    alpha = np.zeros(6)
    start = _force(0.0, rate_rad_s)
    for _ in range(100):  # settle at the start wrench
        if preview:
            assert isinstance(alloc, LookAheadAllocator)
            alloc.set_preview([start] * alloc.n_preview)
        alpha = alloc.allocate(start, alpha, DT_S).alpha_rad
    errors = []
    for k in range(int((SWEEP_START_S + math.pi / rate_rad_s + 0.8) / DT_S)):
        t = k * DT_S
        w = _force(t, rate_rad_s)
        if preview:
            assert isinstance(alloc, LookAheadAllocator)
            alloc.set_preview([_force(t + h, rate_rad_s) for h in alloc.preview_offsets_s])
        res = alloc.allocate(w, alpha, DT_S)
        alpha = res.alpha_rad
        errors.append(float(np.linalg.norm(MODEL.wrench(res.alpha_rad, res.omega_sq)[:3] - w[:3])))
    return np.array(errors)


def test_lookahead_without_preview_is_the_paper_step_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    paper, ahead = SingularityHandlingAllocator(MODEL), LookAheadAllocator(MODEL)
    a_p = a_l = np.zeros(6)
    for _ in range(300):
        w = np.r_[rng.normal(0.0, 20.0, 3), rng.normal(0.0, 1.0, 3)]
        meas = a_p + rng.normal(0.0, 0.01, 6)
        rp, rl = paper.allocate(w, a_p, DT_S, meas), ahead.allocate(w, a_l, DT_S, meas)
        for x, y in ((rp.alpha_rad, rl.alpha_rad), (rp.omega_sq, rl.omega_sq), (rp.u, rl.u)):
            assert np.array_equal(x, y)
        assert rp.k_t == rl.k_t
        a_p, a_l = rp.alpha_rad, rl.alpha_rad


def test_paper_allocator_falls_behind_a_fast_sweep_through_the_arm_axis() -> None:
    err = _sweep_force_errors(SingularityHandlingAllocator(MODEL), 1.0, preview=False)
    # The frozen arm pair swings half a turn after the force passed their axis.
    assert err.max() > 4.0
    assert (err > 2.0).sum() * DT_S > 0.3


def test_lookahead_allocator_keeps_up_with_the_same_sweep() -> None:
    err = _sweep_force_errors(LookAheadAllocator(MODEL), 1.0, preview=True)
    # What is left is the paper's own on-target shortfall: the k_t bias costs ~3 % of the
    # thrust near the z_b-axis (1.2 N of the weight), which the look-ahead keeps as it is.
    assert err.max() < 1.5
    assert (err > 2.0).sum() == 0


def test_lookahead_allocator_cuts_the_shortfall_of_a_faster_sweep() -> None:
    paper = _sweep_force_errors(SingularityHandlingAllocator(MODEL), 4.0, preview=False)
    ahead = _sweep_force_errors(LookAheadAllocator(MODEL), 4.0, preview=True)
    assert ahead.max() < 0.5 * paper.max()
    assert (ahead > 2.0).sum() < 0.5 * (paper > 2.0).sum()


def test_preview_out_of_reach_starts_the_arm_moving_before_the_paper_would() -> None:
    ahead = LookAheadAllocator(MODEL)
    hover = np.r_[0.0, 0.0, MODEL.weight_n, 0.0, 0.0, 0.0]
    alpha = ahead.allocate(hover, np.zeros(6), DT_S).alpha_rad
    for _ in range(200):
        alpha = ahead.allocate(hover, alpha, DT_S).alpha_rad
    settled = alpha.copy()
    # From ~0.4 s on the force points along y_b (between arms): arms 1 and 4 (0-based 0 and 3,
    # along x_b) must tilt by ~90 deg, more than 4 rad/s allows in the time left.
    lateral = np.r_[0.0, MODEL.weight_n, 0.0, 0.0, 0.0, 0.0]
    offsets = ahead.preview_offsets_s
    ahead.set_preview([hover if h < 0.3 else lateral for h in offsets])
    moved = ahead.allocate(hover, settled, DT_S).alpha_rad
    paper = SingularityHandlingAllocator(MODEL).allocate(hover, settled, DT_S).alpha_rad
    step = MODEL.tilt_rate_limit_rad_s * DT_S
    assert np.abs(paper - settled).max() < 1e-9  # the paper's arms stay at the hover tilt
    assert np.isclose(np.abs(moved - settled).max(), step)  # look-ahead: at the rate limit


def test_rotor_speeds_at_lagging_tilts_reproduce_the_wrench_better_than_the_projection() -> None:
    ahead = LookAheadAllocator(MODEL)
    w = np.array([15.0, -8.0, 30.0, 0.3, -0.2, 0.1])
    target = SingularityHandlingAllocator(MODEL).allocate(w, np.zeros(6), 10.0).alpha_rad
    lagging = target + np.radians([20.0, -15.0, 10.0, -20.0, 15.0, -10.0])
    u = MODEL.allocation_pinv() @ w
    a = lagging[np.arange(12) % 6]
    proj = np.clip(np.sin(a) * u[0::2] + np.cos(a) * u[1::2], 0.0, ahead.omega_sq_max)
    solved = ahead.rotor_speeds(w, lagging, u)
    err_proj = np.linalg.norm(MODEL.wrench(lagging, proj) - w)
    err_solved = np.linalg.norm(MODEL.wrench(lagging, solved) - w)
    assert err_proj > 1.0
    assert err_solved < 0.05 * err_proj
    assert (solved >= 0.0).all() and (solved <= ahead.omega_sq_max).all()


def test_preview_at_the_hover_tilts_leaves_the_rotor_speeds_as_the_paper_sets_them() -> None:
    # The preview starting (a trajectory's first period) must not kick the vehicle: with the
    # arms at their target the re-solve aims at the wrench the projection gives.
    paper, ahead = SingularityHandlingAllocator(MODEL), LookAheadAllocator(MODEL)
    hover = np.r_[0.0, 0.0, MODEL.weight_n, 0.0, 0.0, 0.0]
    a = np.zeros(6)
    for _ in range(100):  # to the k_t-biased hover tilts
        a = paper.allocate(hover, a, DT_S).alpha_rad
    ahead.set_preview([hover] * ahead.n_preview)
    r = ahead.allocate(hover, a, DT_S, a)
    p = paper.allocate(hover, a, DT_S, a)
    np.testing.assert_array_equal(r.alpha_rad, p.alpha_rad)
    np.testing.assert_allclose(MODEL.wrench(a, r.omega_sq), MODEL.wrench(a, p.omega_sq),
                               atol=1e-4)


def test_preview_with_a_bad_shape_or_non_finite_values_is_refused() -> None:
    ahead = LookAheadAllocator(MODEL)
    assert isinstance(ahead, PreviewAllocator)
    assert not isinstance(SingularityHandlingAllocator(MODEL), PreviewAllocator)
    with pytest.raises(ValueError, match="shape"):
        ahead.set_preview(np.zeros((ahead.n_preview + 1, 6)))
    with pytest.raises(ValueError, match="shape"):
        ahead.set_preview(np.zeros(6))
    with pytest.raises(ValueError, match="finite"):
        ahead.set_preview(np.full((2, 6), np.nan))


def test_horizon_is_half_a_turn_at_the_rate_limit() -> None:
    ahead = LookAheadAllocator(MODEL)
    assert math.isclose(ahead.horizon_s, math.pi / MODEL.tilt_rate_limit_rad_s)
    assert math.isclose(ahead.preview_offsets_s[-1], ahead.horizon_s)
    ahead.tilt_rate_limit_rad_s = 0.0
    assert ahead.preview_offsets_s.size == 0
