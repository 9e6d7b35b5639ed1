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
from functools import lru_cache
from typing import Any

from voliro_core.model import ConfigError

from voliro_sim.campaign.sampling import SECTIONS, FlightInputs, flight_inputs, inputs_of
from voliro_sim.campaign.spec import LoadedSpec
from voliro_sim.flight.headless import Geofence, fly_trajectory
from voliro_sim.physics import SimConfigError
from voliro_sim.physics.world import SimWorld, sim_world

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


@lru_cache(maxsize=4)
def _loaded(portable_json: str) -> LoadedSpec:
    return LoadedSpec.from_portable(json.loads(portable_json))


def world_inputs(loaded: LoadedSpec, inputs: FlightInputs) -> dict[str, float]:
    """The flight's world inputs (model errors, disturbances, sensors) by column."""
    return {col: inputs.values[col] for sec, col, _ in inputs_of(loaded) if sec in SECTIONS}


def world_effects(loaded: LoadedSpec) -> dict[str, bool]:
    """The campaign's effects (one value for all its flights)."""
    return loaded.spec.flights.effects.model_dump()


def flight_world(loaded: LoadedSpec, inputs: FlightInputs) -> SimWorld:
    """The flight's simulated world (physics.world.sim_world, as the live simulator's SIM_
    parameters give it); SimConfigError/ConfigError naming a value it refuses."""
    return sim_world(loaded.model, world_inputs(loaded, inputs), world_effects(loaded),
                     inputs.seed)


def flight_params(loaded: LoadedSpec, inputs: FlightInputs) -> dict[str, float]:
    return {col: inputs.values[col] for sec, col, _ in inputs_of(loaded) if sec == "params"}


def fly_one(loaded: LoadedSpec, index: int) -> dict[str, Any]:
    """Fly flight ``index`` of the campaign; its results row (inputs, metrics, outcome)."""
    inputs = flight_inputs(loaded, index)
    row: dict[str, Any] = {**inputs.as_row(), "spec_hash": loaded.hash, "attempts": 1,
                           "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        world = flight_world(loaded, inputs)
    except (SimConfigError, ConfigError) as exc:
        return {**row, "status": "error", "failure": str(exc), "finished_at": time.time()}
    fence = Geofence(loaded.spec.geofence_m, loaded.spec.geofence_m)
    result = fly_trajectory(loaded.model, loaded.trajectories[inputs.trajectory], world.config,
                            seed=world.seed, geofence=fence,
                            params=flight_params(loaded, inputs), true_model=world.true_model)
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
