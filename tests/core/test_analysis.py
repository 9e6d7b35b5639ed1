"""Analysis: envelopes (allocator and physical), condition maps, hover efficiency, summary."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import linprog
from voliro_core.analysis import (
    condition_map,
    envelope_summary,
    fibonacci_sphere,
    force_envelope_allocator,
    force_envelope_certificate,
    force_envelope_physical,
    hover_efficiency,
    torque_envelope_allocator,
    torque_envelope_certificate,
    torque_envelope_physical,
)
from voliro_core.model import VehicleModel

N_DIRECTIONS = 600
RNG_SEED = 11
Z_B = np.array([[0.0, 0.0, 1.0]])


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


@pytest.fixture(scope="module")
def sphere() -> np.ndarray:
    return fibonacci_sphere(N_DIRECTIONS)


def test_fibonacci_sphere_unit_and_uniform() -> None:
    d = fibonacci_sphere(1001)
    assert d.shape == (1001, 3)
    np.testing.assert_allclose(np.linalg.norm(d, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(d.mean(axis=0), 0.0, atol=2e-3)
    # Covariance of a uniform sphere is I/3.
    np.testing.assert_allclose(d.T @ d / len(d), np.eye(3) / 3.0, atol=2e-3)
    with pytest.raises(ValueError, match="n must be"):
        fibonacci_sphere(0)


def test_bad_directions_rejected(model: VehicleModel) -> None:
    with pytest.raises(ValueError, match="non-zero"):
        force_envelope_allocator(model, np.zeros((2, 3)))
    with pytest.raises(ValueError, match="shape"):
        condition_map(model, np.ones((4, 2)), handled=True)
    with pytest.raises(ValueError, match="limit"):
        force_envelope_physical(model, Z_B, limit="half")  # type: ignore[arg-type]


# ------------------------------------------------------------------ envelopes
def test_force_envelope_min_exceeds_weight(model: VehicleModel, sphere: np.ndarray) -> None:
    """Pose-omnidirectional: at the 80 % limit the vehicle can hold its weight in any pose."""
    assert force_envelope_allocator(model, sphere).min() > model.weight_n
    assert force_envelope_physical(model, sphere).min() > model.weight_n


def test_horizontal_hover_max_force_matches_paper(model: VehicleModel) -> None:
    """150 N at full thrust (6 coaxial pairs of 25 N), 120 N at the 80 % limit."""
    for fn in (force_envelope_physical, force_envelope_allocator):
        assert fn(model, Z_B, limit="full")[0] == pytest.approx(150.0, rel=1e-9)
        assert fn(model, Z_B, limit="limit")[0] == pytest.approx(120.0, rel=1e-9)


def test_force_envelope_known_directions(model: VehicleModel) -> None:
    """Along an arm axis only 4 arms help, each at sin(60 deg): 4 x 20 N x 0.866 = 69.3 N;
    between two arms (y_b) 2 arms at full and 4 at sin(30 deg): 2 x 20 + 4 x 10 = 80 N."""
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    np.testing.assert_allclose(
        force_envelope_physical(model, dirs), [80.0 * math.sqrt(3) / 2, 80.0], rtol=1e-6
    )


@pytest.mark.parametrize("handled", [False, True])
def test_allocator_envelope_never_exceeds_physical(
    model: VehicleModel, sphere: np.ndarray, handled: bool
) -> None:
    f_alloc = force_envelope_allocator(model, sphere, handled=handled)
    f_phys = force_envelope_certificate(model, sphere)
    assert np.all(f_alloc <= f_phys.upper * (1 + 1e-9))
    t_alloc = torque_envelope_allocator(model, sphere, handled=handled)
    t_phys = torque_envelope_certificate(model, sphere)
    assert np.all(t_alloc <= t_phys.upper * (1 + 1e-9))
    # The comparison is not vacuous: the allocator reaches the maximum somewhere (hover) and
    # falls clearly short elsewhere (e.g. along an arm axis).
    ratio = f_alloc / f_phys.upper
    assert ratio.max() > 0.99 and ratio.min() < 0.95


def test_physical_envelope_certificate_is_tight(model: VehicleModel, sphere: np.ndarray) -> None:
    for cert in (
        force_envelope_certificate(model, sphere),
        torque_envelope_certificate(model, sphere),
    ):
        assert np.all(cert.lower <= cert.upper * (1 + 1e-12))
        assert cert.relative_gap.max() < 1e-3
        # The certified primal is feasible: every rotor inside its thrust disk.
        per_rotor = np.linalg.norm(cert.primal.reshape(len(sphere), 12, 2), axis=2)
        assert per_rotor.max() <= model.rotor_limit_thrust_n * (1 + 1e-9)


def _shared_tilt_lp(model: VehicleModel, alpha: np.ndarray, ray: np.ndarray) -> float:
    """max s with A_alpha(alpha) f = s e, 0 <= f <= limit: a truly achievable value (one tilt
    per arm shared by both rotors)."""
    A = model.effectiveness(alpha) / model.c_f
    cost = np.zeros(13)
    cost[-1] = -1.0
    res = linprog(
        cost,
        A_eq=np.hstack([A, -ray[:, None]]),
        b_eq=np.zeros(6),
        bounds=[(0.0, model.rotor_limit_thrust_n)] * 12 + [(0.0, None)],
    )
    assert res.success
    return float(-res.fun)


@pytest.mark.parametrize("kind", ["force", "torque"])
def test_physical_envelope_is_achievable_with_shared_tilt(model: VehicleModel, kind: str) -> None:
    """The SOCP lets the two rotors of an arm tilt apart; with the tilt of their summed thrust
    shared, the LP over thrusts reaches the SOCP bound (force) or within 0.1 % (torque, where
    the relaxation can use the drag torque of split tilts)."""
    rng = np.random.default_rng(RNG_SEED)
    dirs = np.concatenate([np.eye(3), rng.normal(size=(5, 3))])
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    cert = (force_envelope_certificate if kind == "force" else torque_envelope_certificate)(
        model, dirs
    )
    tol = 1e-5 if kind == "force" else 1.5e-3
    for d, upper, x in zip(dirs, cert.upper, cert.primal, strict=True):
        ray = np.concatenate([d, np.zeros(3)] if kind == "force" else [np.zeros(3), d])
        xs, xc = x[0::2], x[1::2]
        alpha = np.arctan2(xs[:6] + xs[6:], xc[:6] + xc[6:])
        achievable = _shared_tilt_lp(model, alpha, ray)
        assert achievable <= upper * (1 + 1e-9)
        assert achievable >= upper * (1 - tol)


def test_envelopes_scale_with_rotor_bound(model: VehicleModel, sphere: np.ndarray) -> None:
    ratio = model.rotor_full_thrust_n / model.rotor_limit_thrust_n
    np.testing.assert_allclose(
        torque_envelope_physical(model, sphere[:50], limit="full"),
        ratio * torque_envelope_physical(model, sphere[:50]),
        rtol=1e-4,
    )
    np.testing.assert_allclose(
        force_envelope_allocator(model, sphere, limit="full"),
        ratio * force_envelope_allocator(model, sphere),
        rtol=1e-12,
    )


# ------------------------------------------------------------------ condition maps
def test_condition_map_plain_singular_handled_bounded(
    model: VehicleModel, sphere: np.ndarray
) -> None:
    special = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    plain = condition_map(model, special, handled=False)
    handled = condition_map(model, special, handled=True)
    assert np.all(plain > 1e12)  # rank 4 on the z_b-axis, rank 5 in the z_b-plane
    assert np.all(handled < 100.0)
    # Away from the singular sets the handling changes nothing (k_t = 0).
    cond_p = condition_map(model, sphere, handled=False)
    cond_h = condition_map(model, sphere, handled=True)
    z = np.abs(sphere[:, 2])
    far = (z < math.cos(math.radians(12))) & (z > math.sin(math.radians(12)))
    np.testing.assert_allclose(cond_h[far], cond_p[far], rtol=1e-9)
    assert np.median(cond_h) < 100.0


# ------------------------------------------------------------------ hover efficiency
def test_hover_efficiency_horizontal_is_best_case(model: VehicleModel) -> None:
    h = hover_efficiency(model, Z_B)
    np.testing.assert_allclose(h.rotor_thrust_n[0], model.weight_n / 12, rtol=1e-10)
    assert h.power_w[0] == pytest.approx(model.hover_power_w)
    assert h.eta_p[0] == pytest.approx(1.0)
    assert h.eta_f[0] == pytest.approx(1.0)


def test_hover_efficiency_sideways_wastes_force(model: VehicleModel, sphere: np.ndarray) -> None:
    """Hovering with gravity along an arm axis: the 4 other arms thrust at 30 deg to it,
    so eta_f = cos(30 deg); everything is at most as efficient as horizontal hover."""
    h = hover_efficiency(model, np.array([[1.0, 0.0, 0.0]]))
    assert h.eta_f[0] == pytest.approx(math.cos(math.radians(30.0)), rel=1e-9)
    assert h.eta_p[0] < 1.0
    hs = hover_efficiency(model, sphere)
    assert np.all(hs.eta_p <= 1.0 + 1e-12) and np.all(hs.eta_p > 0.0)
    assert np.all(hs.eta_f <= 1.0 + 1e-12) and np.all(hs.eta_f > 0.0)
    assert np.all(hs.rotor_thrust_n >= 0.0)
    np.testing.assert_allclose(hs.power_w, model.rotor_power_w(hs.rotor_thrust_n).sum(axis=1))
    assert hs.feasible.all()  # pose-omnidirectional within the rotor limit


# ------------------------------------------------------------------ summary
def test_envelope_summary_keys_and_consistency(model: VehicleModel) -> None:
    s = envelope_summary(model, n=400)
    json.dumps(s)  # plain JSON types only
    for key in (
        "force_min_N",
        "force_max_N",
        "horizontal_hover_max_force_N",
        "torque_min_Nm",
        "cond_max_plain",
        "cond_max_handled",
    ):
        assert key in s
    assert s["force_min_N"] > s["weight_N"] and s["pose_omnidirectional"]
    assert s["horizontal_hover_max_force_N"] == pytest.approx(150.0)
    assert s["horizontal_hover_max_force_limit_N"] == pytest.approx(120.0)
    assert s["force_min_N"] <= s["force_min_physical_N"]
    assert s["torque_min_Nm"] <= s["torque_min_physical_Nm"]
    assert s["cond_max_handled"] < 1e-6 * s["cond_max_plain"]
