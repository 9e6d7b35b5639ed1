"""The efficiency formulas every part uses: eta_P = p_h / p, eta_f = ||F_b|| / sum f_j."""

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


def test_power_efficiency_is_hover_power_over_power_nan_without_power() -> None:
    got = power_efficiency(400.0, [400.0, 800.0, 0.0, -5.0, np.nan])
    np.testing.assert_allclose(got[:2], [1.0, 0.5])
    assert np.isnan(got[2:]).all()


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
