"""The efficiency formulas every part uses: eta_P = P_ideal(||F_b||) / p (p_h / p in hover),
eta_f = ||F_b|| / sum f_j."""

from __future__ import annotations

import math

import numpy as np
import pytest
from voliro_core.analysis import force_efficiency, power_efficiency, rotor_force_b
from voliro_core.model import ARM_OF_ROTOR, N_ARMS, N_ROTORS, VehicleModel

RNG_SEED = 3
N_SAMPLES = 200


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def test_power_efficiency_hover_form_is_hover_power_over_power_nan_without_power(
    model: VehicleModel,
) -> None:
    p_h = model.hover_power_w
    got = power_efficiency(model, [p_h, 2 * p_h, 0.0, -5.0, np.nan], None, reference="hover")
    np.testing.assert_allclose(got[:2], [1.0, 0.5])
    assert np.isnan(got[2:]).all()


def test_power_efficiency_in_flight_is_ideal_power_for_the_net_force(
    model: VehicleModel,
) -> None:
    # At the weight it is the paper's p_h / p; at 0.7 of it the ideal power is less (the
    # take-off and landing segments where p_h / p read above 1, issue 14).
    p_h, weight = model.hover_power_w, model.weight_n
    got = power_efficiency(model, [p_h, p_h, p_h, 0.0], [weight, 0.7 * weight, np.nan, weight])
    assert got[0] == pytest.approx(1.0)
    assert 0.0 < got[1] < 1.0
    assert got[1] == pytest.approx(12 * model.rotor_power_w(0.7 * weight / 12) / p_h)
    assert np.isnan(got[2:]).all()
    with pytest.raises(ValueError, match="needs the net force"):
        power_efficiency(model, [p_h], None)


def test_force_efficiency_is_force_over_thrust_nan_without_thrust() -> None:
    got = force_efficiency([[3.0, 4.0, 0.0], [0.0, 0.0, 10.0], [1.0, 0.0, 0.0]], [10.0, 10.0, 0.0])
    np.testing.assert_allclose(got[:2], [0.5, 1.0])
    assert np.isnan(got[2])
    assert float(force_efficiency([0.0, 0.0, 2.0], 4.0)) == pytest.approx(0.5)  # one sample


def test_rotor_force_untilted_equal_thrust_is_straight_up(model: VehicleModel) -> None:
    f = np.full(N_ROTORS, 2.0)
    force = rotor_force_b(model, np.zeros(N_ARMS), f)
    np.testing.assert_allclose(force, [0.0, 0.0, 24.0], atol=1e-12)
    assert float(force_efficiency(force, f.sum())) == pytest.approx(1.0)


def test_rotor_force_rows_match_the_model_wrench(model: VehicleModel) -> None:
    """Row-wise over samples, it is the force part of A_alpha(alpha) Omega."""
    rng = np.random.default_rng(RNG_SEED)
    alpha = rng.uniform(-math.pi, math.pi, size=(N_SAMPLES, N_ARMS))
    thrust = rng.uniform(0.0, 20.0, size=(N_SAMPLES, N_ROTORS))
    batch = rotor_force_b(model, alpha, thrust)
    for k in range(N_SAMPLES):
        want = model.wrench(alpha[k], thrust[k] / model.c_f)[:3]
        np.testing.assert_allclose(batch[k], want, rtol=1e-10, atol=1e-9)
        dirs = model.thrust_directions(alpha[k])[ARM_OF_ROTOR]
        np.testing.assert_allclose(batch[k], thrust[k] @ dirs, rtol=1e-12, atol=1e-12)
    eta = force_efficiency(batch, thrust.sum(axis=1))
    assert np.all((eta > 0.0) & (eta <= 1.0 + 1e-12))
