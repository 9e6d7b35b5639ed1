"""Vehicle model: geometry, the paper's A, A_alpha, limits, power; the TOML loader's checks."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from voliro_core.model import (
    ARM_OF_ROTOR,
    DEFAULT_CONFIG_PATH,
    ConfigError,
    VehicleModel,
    VehicleParams,
    u_from,
)

RNG_SEED = 20180101


@pytest.fixture(scope="module")
def model() -> VehicleModel:
    return VehicleModel.default()


def _per_rotor_wrench(model: VehicleModel, alpha: np.ndarray, omega_sq: np.ndarray) -> np.ndarray:
    """Sum of every rotor's force and torque from first principles (NOTES.md geometry)."""
    force = np.zeros(3)
    torque = np.zeros(3)
    z_b = np.array([0.0, 0.0, 1.0])
    for j in range(12):
        i = j % 6
        gamma = math.radians(model.params.geometry.arm_angles_deg[i])
        axis = np.array([math.cos(gamma), math.sin(gamma), 0.0])
        pos = model.params.geometry.arm_length_m * axis
        thrust_dir = math.sin(alpha[i]) * np.cross(axis, z_b) + math.cos(alpha[i]) * z_b
        f = model.params.rotor.thrust_coef_n_s2 * omega_sq[j] * thrust_dir
        spin = model.params.geometry.spin_directions[j]
        force += f
        torque += np.cross(pos, f) - spin * model.params.rotor.drag_ratio_m * f
    return np.concatenate([force, torque])


def test_effectiveness_random_inputs_matches_per_rotor_sum(model: VehicleModel) -> None:
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        alpha = rng.uniform(-2 * math.pi, 2 * math.pi, 6)
        omega_sq = rng.uniform(0.0, model.omega_sq_full, 12)
        expected = _per_rotor_wrench(model, alpha, omega_sq)
        np.testing.assert_allclose(model.wrench(alpha, omega_sq), expected, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(
            model.allocation_matrix() @ u_from(alpha, omega_sq), expected, rtol=1e-12, atol=1e-9
        )


def test_allocation_matrix_shape_and_pinv_gives_identity(model: VehicleModel) -> None:
    A = model.allocation_matrix()
    assert A.shape == (6, 24)
    assert np.linalg.matrix_rank(A) == 6
    np.testing.assert_allclose(A @ model.allocation_pinv(), np.eye(6), atol=1e-10)


def test_allocation_matrix_matches_paper_columns(model: VehicleModel) -> None:
    """Column pair of rotor j as printed in the paper's A (divided by c_f)."""
    A = model.allocation_matrix() / model.c_f
    l_x, c_d = model.arm_length_m, model.c_d
    for j in range(12):
        g = model.gamma_rad[ARM_OF_ROTOR[j]]
        s = model.spin[j]
        sg, cg = math.sin(g), math.cos(g)
        sin_col = [sg, -cg, 0.0, -s * c_d * sg, s * c_d * cg, -l_x]
        cos_col = [0.0, 0.0, 1.0, l_x * math.sin(g), -l_x * math.cos(g), -s * c_d]
        np.testing.assert_allclose(A[:, 2 * j], sin_col, atol=1e-12)
        np.testing.assert_allclose(A[:, 2 * j + 1], cos_col, atol=1e-12)


def test_rotor_limits_paper_numbers(model: VehicleModel) -> None:
    assert model.rotor_limit_thrust_n == pytest.approx(10.0)  # 20 N per arm at 80 %
    assert 12 * model.rotor_full_thrust_n == pytest.approx(150.0)
    assert model.omega_sq_limit * model.c_f == pytest.approx(10.0)


def test_power_hover_is_sum_of_rotor_power(model: VehicleModel) -> None:
    per_rotor = model.rotor_power_w(model.weight_n / 12)
    assert model.hover_power_w == pytest.approx(12 * float(per_rotor))
    # Power grows with thrust, is never negative (negative thrust counts as 0 N).
    p = model.rotor_power_w(np.array([-1.0, 0.0, 1.0, 5.0, 10.0]))
    assert np.all(np.diff(p[1:]) > 0) and p[0] == p[1] >= 0.0


# ------------------------------------------------------------------ config loader
def _default_dict() -> dict[str, Any]:
    return tomllib.loads(Path(DEFAULT_CONFIG_PATH).read_text(encoding="utf-8"))


def test_config_default_loads_every_table() -> None:
    params = VehicleParams.from_file(DEFAULT_CONFIG_PATH)
    assert params.mass.mass_kg == 4.0
    assert set(params.to_dict()) == set(_default_dict())


def test_config_missing_file_names_path(tmp_path: Path) -> None:
    missing = tmp_path / "nope.toml"
    with pytest.raises(ConfigError, match=r"nope\.toml"):
        VehicleModel.from_file(missing)


def test_config_invalid_toml_rejected(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[mass\nmass_kg = 4", encoding="utf-8")
    with pytest.raises(ConfigError, match="not valid TOML"):
        VehicleModel.from_file(bad)


@pytest.mark.parametrize(
    ("table", "key", "value", "message"),
    [
        ("mass", "mass_kg", "heavy", r"mass\.mass_kg must be a number"),
        ("mass", "mass_kg", True, r"mass\.mass_kg must be a number"),
        ("mass", "mass_kg", -4.0, r"mass\.mass_kg = -4\.0 is out of range"),
        ("mass", "mass_kg", math.inf, r"mass\.mass_kg must be finite"),
        ("mass", "mass_kg", math.nan, r"mass\.mass_kg must be finite"),
        ("rotor", "limit_fraction", 1.5, r"rotor\.limit_fraction = 1\.5 is out of range"),
        ("mass", "inertia_diag_kg_m2", [0.1, 0.1], r"mass\.inertia_diag_kg_m2 must have 3"),
        ("mass", "inertia_diag_kg_m2", 0.1, r"mass\.inertia_diag_kg_m2 must be a list"),
        ("mass", "inertia_diag_kg_m2", [0.1, "x", 0.1], r"kg_m2\[1\] must be a number"),
        ("battery", "cells_series", 6.5, r"battery\.cells_series must be an integer"),
        ("geometry", "spin_directions", [1] * 6 + [0] * 6, r"spin_directions entries must be"),
        ("singularity", "phi_0_deg", 20.0, r"phi_0_deg must be below singularity\.phi_d_deg"),
        ("tilt", "rate_limit_rad_s", 0.0, r"tilt\.rate_limit_rad_s = 0\.0 is out of range"),
    ],
)
def test_config_bad_value_rejected_naming_key(
    table: str, key: str, value: Any, message: str
) -> None:
    data = _default_dict()
    data[table][key] = value
    with pytest.raises(ConfigError, match=message):
        VehicleParams.from_dict(data)


def test_config_missing_key_rejected_naming_key() -> None:
    data = _default_dict()
    del data["rotor"]["drag_ratio_m"]
    with pytest.raises(ConfigError, match=r"missing key rotor\.drag_ratio_m"):
        VehicleParams.from_dict(data)


def test_config_missing_table_rejected() -> None:
    data = _default_dict()
    del data["controller"]
    with pytest.raises(ConfigError, match=r"missing table \[controller\]"):
        VehicleParams.from_dict(data)


def test_config_unknown_key_rejected() -> None:
    data = _default_dict()
    data["mass"]["mass_lb"] = 8.8
    with pytest.raises(ConfigError, match=r"unknown key mass\.mass_lb"):
        VehicleParams.from_dict(data)


def test_config_file_roundtrip_changes_model(tmp_path: Path) -> None:
    text = (
        Path(DEFAULT_CONFIG_PATH)
        .read_text(encoding="utf-8")
        .replace("mass_kg = 4.0", "mass_kg = 5.0")
    )
    path = tmp_path / "heavy.toml"
    path.write_text(text, encoding="utf-8")
    assert VehicleModel.from_file(path).weight_n == pytest.approx(5.0 * 9.81)
