"""Integrators of the flight software: envelope-derived bounds and conditional integration."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.analysis import envelope_maps, summarize_maps
from voliro_core.model import VehicleModel
from voliro_core.types import KinematicState, Setpoint
from voliro_sim.flight.antiwindup import integral_limits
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
