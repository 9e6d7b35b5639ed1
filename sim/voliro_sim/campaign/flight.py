"""One campaign flight: its inputs mapped onto the simulator, flown by `fly_trajectory` (the
code path of `voliro-sim fly`), returned as one results row (docs/campaigns.md, schema).

`run_flight` is the worker entry point of both the process pool and Ray: it takes the spec as
plain data and an index, so it pickles small and rebuilds everything it needs.
"""

from __future__ import annotations

import json
import os
import socket
import time
import traceback
from dataclasses import replace
from functools import lru_cache
from typing import Any

from voliro_core.model import ConfigError, VehicleModel, VehicleParams

from voliro_sim.campaign.sampling import FlightInputs, flight_inputs, inputs_of
from voliro_sim.campaign.spec import LoadedSpec
from voliro_sim.flight.headless import Geofence, fly_trajectory
from voliro_sim.physics import SimConfig, SimConfigError

# Metrics of FlightResult.to_json() kept per flight (NaN where a flight has no samples).
METRICS = (
    "pos_err_max_m", "pos_err_rms_m", "att_err_max_deg", "att_err_rms_deg",
    "estimate_pos_err_max_m", "estimate_pos_err_rms_m", "estimate_att_err_max_deg",
    "estimate_att_err_rms_deg", "energy_J", "power_mean_W", "eta_P_mean", "eta_f_mean",
    "flown_s", "sim_time_s", "wall_time_s",
)
# The flight's outcome: ok, crashed, geofence (left it), incomplete (refused command,
# timeout), error (bad input or an exception in the worker), worker_died.
STATUSES = ("ok", "crashed", "geofence", "incomplete", "error", "worker_died")

# Model errors that change the simulated vehicle's config (the controller keeps the nominal
# model): spec key -> (table, keys) of VehicleParams.
_TRUE_MODEL_SCALES: dict[str, tuple[str, tuple[str, ...]]] = {
    "inertia_scale": ("mass", ("inertia_diag_kg_m2",)),
    "thrust_coef_scale": ("rotor", ("thrust_coef_n_s2",)),
    "drag_ratio_scale": ("rotor", ("drag_ratio_m",)),
    "rotor_time_constant_scale": ("rotor", ("time_constant_up_s", "time_constant_down_s")),
    "servo_bandwidth_scale": ("tilt", ("servo_bandwidth_rad_s",)),
}


@lru_cache(maxsize=4)
def _loaded(portable_json: str) -> LoadedSpec:
    return LoadedSpec.from_portable(json.loads(portable_json))


def sim_config(loaded: LoadedSpec, inputs: FlightInputs) -> SimConfig:
    """SimConfig of a flight: effects, mass/CoM errors, wind, gusts and sensor noise."""
    v = inputs.values
    fx = loaded.spec.flights.effects
    base = SimConfig()
    cfg = replace(
        base,
        coaxial_interference=fx.coaxial_interference,
        airflow_interference=fx.airflow_interference,
        mass_error_fraction=v.get("mass", base.mass_error_fraction),
        com_error_m=(v.get("com_x_m", 0.0), v.get("com_y_m", 0.0), v.get("com_z_m", 0.0)),
        wind_mean_m_s=(v.get("wind_e_m_s", 0.0), v.get("wind_n_m_s", 0.0),
                       v.get("wind_u_m_s", 0.0)),
        wind_gust_std_m_s=v.get("gust_std_m_s", base.wind_gust_std_m_s),
        wind_gust_tau_s=v.get("gust_tau_s", base.wind_gust_tau_s),
        mocap_position_noise_m=v.get("mocap_position_noise_m", base.mocap_position_noise_m),
        mocap_attitude_noise_deg=v.get("mocap_attitude_noise_deg",
                                       base.mocap_attitude_noise_deg),
        mocap_latency_s=v.get("mocap_latency_s", base.mocap_latency_s),
        gyro_noise_rad_s=v.get("gyro_noise_rad_s", base.gyro_noise_rad_s),
    )
    return cfg.validated()


def true_model(model: VehicleModel, inputs: FlightInputs) -> VehicleModel | None:
    """The simulated vehicle with the spec's scale errors (None: none given); its config is
    re-validated, so a scale that leaves a key's range fails the flight naming the key."""
    scales = {k: inputs.values[k] for k in _TRUE_MODEL_SCALES if k in inputs.values}
    if not scales:
        return None
    data = model.params.to_dict()
    for key, scale in scales.items():
        table, names = _TRUE_MODEL_SCALES[key]
        for name in names:
            value = data[table][name]
            data[table][name] = [x * scale for x in value] if isinstance(value, list) \
                else value * scale
    return VehicleModel(VehicleParams.from_dict(data, source="model errors"))


def flight_params(loaded: LoadedSpec, inputs: FlightInputs) -> dict[str, float]:
    return {col: inputs.values[col] for sec, col, _ in inputs_of(loaded) if sec == "params"}


def fly_one(loaded: LoadedSpec, index: int) -> dict[str, Any]:
    """Fly flight ``index`` of the campaign; its results row (inputs, metrics, outcome)."""
    inputs = flight_inputs(loaded, index)
    row: dict[str, Any] = {**inputs.as_row(), "spec_hash": loaded.hash, "attempts": 1,
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        cfg = sim_config(loaded, inputs)
        physical = true_model(loaded.model, inputs)
    except (SimConfigError, ConfigError) as exc:
        return {**row, "status": "error", "failure": str(exc), "finished_at": time.time()}
    fence = Geofence(loaded.spec.geofence_m, loaded.spec.geofence_m)
    result = fly_trajectory(loaded.model, loaded.trajectories[inputs.trajectory], cfg,
                            seed=inputs.seed, geofence=fence,
                            params=flight_params(loaded, inputs), true_model=physical)
    out = result.to_json()
    if result.crashed:
        status = "crashed"
    elif result.geofence_violation is not None:
        status = "geofence"
    elif result.failure is not None:
        status = "incomplete"
    else:
        status = "ok"
    row.update({m: out[m] for m in METRICS})
    row.update(status=status, crashed=result.crashed,
               failure=result.failure or result.geofence_violation, finished_at=time.time())
    return row


def run_flight(portable_json: str, index: int) -> dict[str, Any]:
    """Worker entry point: never raises for a flight's own failure (it becomes the row)."""
    loaded = _loaded(portable_json)
    try:
        return fly_one(loaded, index)
    except Exception as exc:  # a defect in one flight must not stop the campaign
        inputs = flight_inputs(loaded, index)
        return {**inputs.as_row(), "spec_hash": loaded.hash, "attempts": 1,
                "worker": f"{socket.gethostname()}:{os.getpid()}", "status": "error",
                "failure": f"{type(exc).__name__}: {exc}\n{traceback.format_exc(limit=5)}",
                "finished_at": time.time()}
