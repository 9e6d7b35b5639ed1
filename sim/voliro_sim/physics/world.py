"""The simulated world of one flight: (inputs, effects, seed) -> (SimConfig, true vehicle).

The one mapping from a campaign flight's world inputs (the columns of
``voliro_core.sim_inputs.SIM_INPUT_PARAMS``: model errors, disturbances, sensor noise) and
effects onto what the physics runs: campaign flights (``voliro_sim.campaign.flight``) and the
live simulator's ``SIM_`` parameters (``voliro_sim.flight.world_params``) both call
``sim_world``, so a flight flown from its parameters is the campaign's flight.

Model errors change the *simulated* vehicle only; the controller keeps the nominal model (the
errors are the world's). Mass and CoM errors go to SimConfig; the scales go to a true
``VehicleModel`` whose config is re-validated, so a scale that leaves a key's range is refused
naming the key. ``INPUT_RANGES`` is what a campaign spec accepts for each input (its
validators use it) and the ``SIM_`` parameters' ranges.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

from voliro_core.model import VehicleModel, VehicleParams

from voliro_sim.physics.config import SimConfig

# Model errors that change the simulated vehicle's config: input -> (table, keys) of
# VehicleParams, each key multiplied by the scale.
TRUE_MODEL_SCALES: Mapping[str, tuple[str, tuple[str, ...]]] = {
    "inertia_scale": ("mass", ("inertia_diag_kg_m2",)),
    "thrust_coef_scale": ("rotor", ("thrust_coef_n_s2",)),
    "drag_ratio_scale": ("rotor", ("drag_ratio_m",)),
    "rotor_time_constant_scale": ("rotor", ("time_constant_up_s", "time_constant_down_s")),
    "servo_bandwidth_scale": ("tilt", ("servo_bandwidth_rad_s",)),
}

_SCALE = (0.05, 20.0)
_NON_NEGATIVE = (0.0, math.inf)
_ANY = (-math.inf, math.inf)
# Admissible values of each input (inclusive). A value inside can still be refused by
# SimConfig.validated (mass error in (-0.5, 1)) or the vehicle config's ranges: sim_world
# raises then, naming the field.
INPUT_RANGES: Mapping[str, tuple[float, float]] = {
    "mass": (-0.9, 10.0),
    "com_x_m": _ANY, "com_y_m": _ANY, "com_z_m": _ANY,
    **{k: _SCALE for k in TRUE_MODEL_SCALES},
    "wind_e_m_s": _ANY, "wind_n_m_s": _ANY, "wind_u_m_s": _ANY,
    "gust_std_m_s": _NON_NEGATIVE,
    "gust_tau_s": (1e-3, math.inf),
    "mocap_position_noise_m": _NON_NEGATIVE,
    "mocap_attitude_noise_deg": _NON_NEGATIVE,
    "mocap_latency_s": _NON_NEGATIVE,
    "gyro_noise_rad_s": _NON_NEGATIVE,
}
EFFECTS = ("coaxial_interference", "airflow_interference")
SEED_RANGE = (0, 2**31 - 1)  # int32 (SIM_SEED); numpy's SeedSequence takes any seed >= 0


@dataclass(frozen=True)
class SimWorld:
    """What the physics runs: its settings, the simulated vehicle (None: the nominal model)
    and the seed of the estimator noise and the gusts."""

    config: SimConfig
    true_model: VehicleModel | None
    seed: int


def nominal_inputs(config: SimConfig) -> dict[str, float]:
    """Every input's value in ``config`` (scales 1: the nominal vehicle); ``sim_world`` of
    these and ``config``'s effects gives ``config`` back."""
    c = config
    return {
        "mass": c.mass_error_fraction,
        "com_x_m": c.com_error_m[0], "com_y_m": c.com_error_m[1], "com_z_m": c.com_error_m[2],
        **{k: 1.0 for k in TRUE_MODEL_SCALES},
        "wind_e_m_s": c.wind_mean_m_s[0], "wind_n_m_s": c.wind_mean_m_s[1],
        "wind_u_m_s": c.wind_mean_m_s[2],
        "gust_std_m_s": c.wind_gust_std_m_s, "gust_tau_s": c.wind_gust_tau_s,
        "mocap_position_noise_m": c.mocap_position_noise_m,
        "mocap_attitude_noise_deg": c.mocap_attitude_noise_deg,
        "mocap_latency_s": c.mocap_latency_s,
        "gyro_noise_rad_s": c.gyro_noise_rad_s,
    }


def sim_world(
    model: VehicleModel,
    inputs: Mapping[str, float],
    effects: Mapping[str, bool],
    seed: int,
    base: SimConfig | None = None,
) -> SimWorld:
    """The world of a flight: ``base`` (default SimConfig()) with ``inputs`` (input -> value;
    an input not given keeps base's value, a scale 1) and ``effects`` (absent: off).

    Raises SimConfigError or ConfigError naming the field a value leaves admissible, and
    ValueError for an unknown input or effect.
    """
    unknown = sorted(set(inputs) - set(INPUT_RANGES)) + sorted(set(effects) - set(EFFECTS))
    if unknown:
        raise ValueError(f"unknown world inputs {', '.join(unknown)}")
    if not SEED_RANGE[0] <= seed <= SEED_RANGE[1]:
        raise ValueError(f"seed {seed} is outside [{SEED_RANGE[0]}, {SEED_RANGE[1]}]")
    b = base if base is not None else SimConfig()
    v = {**nominal_inputs(b), **inputs}
    cfg = replace(
        b,
        coaxial_interference=bool(effects.get("coaxial_interference", False)),
        airflow_interference=bool(effects.get("airflow_interference", False)),
        mass_error_fraction=v["mass"],
        com_error_m=(v["com_x_m"], v["com_y_m"], v["com_z_m"]),
        wind_mean_m_s=(v["wind_e_m_s"], v["wind_n_m_s"], v["wind_u_m_s"]),
        wind_gust_std_m_s=v["gust_std_m_s"],
        wind_gust_tau_s=v["gust_tau_s"],
        mocap_position_noise_m=v["mocap_position_noise_m"],
        mocap_attitude_noise_deg=v["mocap_attitude_noise_deg"],
        mocap_latency_s=v["mocap_latency_s"],
        gyro_noise_rad_s=v["gyro_noise_rad_s"],
    ).validated()
    return SimWorld(cfg, _true_model(model, v), seed)


def _true_model(model: VehicleModel, values: Mapping[str, float]) -> VehicleModel | None:
    # A scale of exactly 1 changes nothing: without any other, the nominal model (None).
    scales = {k: values[k] for k in TRUE_MODEL_SCALES if values[k] != 1.0}
    if not scales:
        return None
    data = model.params.to_dict()
    for key, scale in scales.items():
        table, names = TRUE_MODEL_SCALES[key]
        for name in names:
            value = data[table][name]
            data[table][name] = (
                [x * scale for x in value] if isinstance(value, list) else value * scale
            )
    return VehicleModel(VehicleParams.from_dict(data, source="model errors"))
