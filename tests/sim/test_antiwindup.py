"""Integrators of the flight software: envelope-derived bounds and integration that stops only
in the wrench directions the allocation's rotor clamps could not deliver."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.analysis import envelope_maps, summarize_maps
from voliro_core.model import VehicleModel
from voliro_core.model.vehicle import u_from
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.flight.antiwindup import integral_limits, limit_step, unmet_wrench
from voliro_sim.flight.control_law import ControlLaw
from voliro_sim.flight.params import ParameterStore

MODEL = VehicleModel.default()
DT = 1.0 / 250.0


def test_integral_bounds_spend_the_envelope_margin_once() -> None:
    """Hand calculation of flight.antiwindup: the three axes' integral force together (the box
    corner, sqrt 3 x one axis) plus the weight is the weakest direction's force."""
    s = summarize_maps(MODEL, envelope_maps(MODEL, 500, "limit"), "limit")
    ki_p, ki_r = 40.0, 300.0
    lim_p, lim_r = integral_limits(MODEL, ki_p, ki_r)
    assert MODEL.weight_n + math.sqrt(3) * MODEL.mass_kg * ki_p * lim_p == pytest.approx(
        s["force_min_N"])
    share = (s["force_min_N"] - MODEL.weight_n) / s["force_min_N"]
    j_max = float(np.max(np.diag(MODEL.inertia_kg_m2)))
    assert math.sqrt(3) * j_max * ki_r * lim_r == pytest.approx(share * s["torque_min_Nm"])
    # The integral action must stay inside the envelope: the old 0.5 m s x 40 did not.
    assert MODEL.mass_kg * ki_p * lim_p < s["force_min_N"] - MODEL.weight_n
    assert integral_limits(MODEL, 0.0, 0.0) == (0.0, 0.0)


def _law(compiled: bool) -> ControlLaw:
    law = ControlLaw(MODEL, ParameterStore(MODEL), DT)
    law.use_compiled = compiled
    return law


@pytest.mark.parametrize("compiled", [True, False])
def test_saturated_allocation_stops_the_integral_growing(compiled: bool) -> None:
    """A position error the vehicle cannot correct because the rotors are at their limit (a
    setpoint acceleration beyond the envelope): the integral of e_p must not wind up."""
    law = _law(compiled)
    est = KinematicState(position_m=np.array([0.0, 0.0, -0.05]))
    far = Setpoint(acceleration_m_s2=np.array([0.0, 0.0, 40.0]))
    law.load_estimate(est)
    for _ in range(200):
        law.step(far, np.zeros(6), integrate=True)
    # Only the first period integrates (no allocation yet has saturated): one step of e_p.
    assert law._int_p[2] == pytest.approx(-0.05 * DT)
    # Unsaturated, the same error integrates every period.
    law2 = _law(compiled)
    law2.load_estimate(est)
    for _ in range(200):
        law2.step(Setpoint(), np.zeros(6), integrate=True)
    assert law2._int_p[2] == pytest.approx(-min(0.05 * DT * 200, law2.int_limits[0]))


def test_compiled_and_plain_integrators_agree_under_saturation() -> None:
    rng = np.random.default_rng(13)
    laws = [_law(True), _law(False)]
    for _ in range(100):
        est = KinematicState(position_m=rng.normal(scale=0.05, size=3))
        sp = Setpoint(acceleration_m_s2=rng.normal(scale=15.0, size=3))
        outs = []
        for law in laws:
            law.load_estimate(est)
            outs.append(law.step(sp, np.zeros(6), integrate=True).desired_wrench_b.copy())
        np.testing.assert_allclose(outs[0], outs[1], rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(laws[0]._integ, laws[1]._integ, atol=1e-12)
        np.testing.assert_allclose(laws[0].alpha_cmd_rad, laws[1].alpha_cmd_rad, atol=1e-12)


def test_unmet_wrench_is_what_the_clamps_removed_from_the_model_wrench() -> None:
    """Hand-checkable identity: for rotor pairs consistent with the tilt angles (u = u(alpha,
    Omega~)), the unmet wrench is VehicleModel.wrench of the unclamped minus the clamped speeds,
    whichever bound each rotor hit."""
    rng = np.random.default_rng(7)
    om_max = MODEL.omega_sq_limit
    for _ in range(20):
        alpha = rng.uniform(-math.pi, math.pi, 6)
        raw = rng.uniform(-0.5 * om_max, 1.5 * om_max, 12)
        clamped = np.clip(raw, 0.0, om_max)
        dw = unmet_wrench(MODEL.allocation_matrix(), u_from(alpha, raw), clamped, alpha, om_max)
        want = MODEL.wrench(alpha, raw) - MODEL.wrench(alpha, clamped)
        np.testing.assert_allclose(dw, want, atol=1e-9 * np.max(np.abs(want)))
    # No rotor at a bound: nothing is unmet.
    inside = np.full(12, 0.5 * om_max)
    assert not np.any(unmet_wrench(MODEL.allocation_matrix(), u_from(np.zeros(6), inside),
                                   inside, np.zeros(6), om_max))


def test_limit_step_removes_only_the_part_asking_for_more_unmet_wrench() -> None:
    """Hand calculation: the integral enters as -weight x integral, so a step s asks for
    -weight s; with 0.5 N unmet along +z a step asking for +z force loses its z part only, and
    a step asking for less +z force (unwinding) is kept whole."""
    unmet = np.array([0.0, 0.0, 0.5])
    np.testing.assert_allclose(limit_step(np.array([0.1, 0.2, -0.3]), unmet, np.ones(3)),
                               [0.1, 0.2, 0.0], atol=1e-15)
    # A unit unmet wrench is no special case.
    np.testing.assert_allclose(limit_step(np.array([0.1, 0.2, -0.3]), np.array([0.0, 0.0, 1.0]),
                                          np.ones(3)), [0.1, 0.2, 0.0], atol=1e-15)
    unwind = np.array([0.1, 0.2, 0.3])
    np.testing.assert_array_equal(limit_step(unwind, unmet, np.ones(3)), unwind)
    # Weighted (attitude: torque = -J k_i int e_R): projected in torque space. Unmet torque
    # along (1, 1, 0) with J = (1, 2, 4): a step (-1, 0, 0) asks for torque (1, 0, 0), whose
    # part along (1, 1, 0)/sqrt 2 is (0.5, 0.5, 0); what is left, (0.5, -0.5, 0), is the
    # step (-0.5, 0.25, 0).
    j = np.array([1.0, 2.0, 4.0])
    np.testing.assert_allclose(limit_step(np.array([-1.0, 0.0, 0.0]), np.array([0.2, 0.2, 0.0]),
                                          j), [-0.5, 0.25, 0.0], atol=1e-15)


@pytest.mark.parametrize("compiled", [True, False])
def test_vertical_saturation_leaves_the_lateral_integral_running(compiled: bool) -> None:
    """Rotors at their limit upwards (a setpoint acceleration beyond the envelope, arms at 0)
    limit the vertical force only: the integral of a lateral position error must keep
    integrating every period (per-rotor saturation froze every axis after one period), while
    the vertical integral asking for more thrust stays frozen after the first period."""
    law = _law(compiled)
    est = KinematicState(position_m=np.array([0.01, -0.02, -0.05]))
    far = Setpoint(acceleration_m_s2=np.array([0.0, 0.0, 40.0]))
    law.load_estimate(est)
    n = 100
    for _ in range(n):
        out = law.step(far, np.zeros(6), integrate=True)
    assert np.min(out.command.omega_rad_s ** 2) >= law.allocator.omega_sq_max  # all clamped
    lim_p = law.int_limits[0]
    assert law._int_p[0] == pytest.approx(min(0.01 * DT * n, lim_p), rel=1e-9)
    assert law._int_p[1] == pytest.approx(max(-0.02 * DT * n, -lim_p), rel=1e-9)
    assert law._int_p[2] == pytest.approx(-0.05 * DT, rel=1e-9)  # the first period only


@pytest.mark.parametrize("compiled", [True, False])
def test_unsaturated_integrals_grow_by_error_times_dt_up_to_their_clamps(compiled: bool) -> None:
    """Hand calculation: constant errors of both signs, nothing saturated: each axis integrates
    e dt per period until it sits at its clamp (+-lim), position and attitude alike."""
    law = _law(compiled)
    axis = np.array([1.0, -1.0, 1.0]) / math.sqrt(3.0)
    angle = 0.05  # rad: e_R = sin(angle) axis
    est = KinematicState(position_m=np.array([0.05, -0.05, 0.02]),
                         quat_wxyz=np.r_[math.cos(angle / 2), math.sin(angle / 2) * axis])
    law.load_estimate(est)
    lim_p, lim_r = law.int_limits
    for n in range(1, 801):
        law.step(Setpoint(), np.zeros(6), integrate=True)
        if n == 100:  # below every clamp
            np.testing.assert_allclose(law._int_p, 100 * DT * est.position_m, rtol=1e-9)
            np.testing.assert_allclose(law._int_R, 100 * DT * math.sin(angle) * axis, rtol=1e-9)
    np.testing.assert_allclose(law._int_p, [lim_p, -lim_p, min(800 * DT * 0.02, lim_p)],
                               rtol=1e-9)
    np.testing.assert_allclose(law._int_R, lim_r * np.sign(axis), rtol=1e-9)
