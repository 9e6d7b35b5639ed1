"""A campaign flight's complete configuration as parameters: the command-line twin of the
Campaigns page's "fly this configuration" (`voliro-sim campaign params DIR INDEX`).

The configuration is what the flight ran with, read from its results row (the inputs as
flown, its seed) and the campaign's manifest (its effects, which inputs are the world's and
which are parameters): the params-section values by their own names, every ``SIM_`` world
parameter (inputs the campaign does not vary at the nominal world's value, the base a
campaign flight starts from), ``SIM_SEED`` and the effects. Written as a QGroundControl
``.params`` file, ``voliro-sim run --params FILE`` starts the simulator in that world with
those parameters; flying the flight's trajectory then repeats the flight live.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
from pydantic import ValidationError
from voliro_core.model import VehicleModel

from voliro_sim.campaign.sampling import SECTIONS
from voliro_sim.campaign.spec import CampaignSpec
from voliro_sim.campaign.store import MANIFEST, StoreError, part_path
from voliro_sim.flight.params import ParameterStore
from voliro_sim.flight.params_file import params_file_text
from voliro_sim.flight.world_params import world_param_values
from voliro_sim.physics import SimConfig
from voliro_sim.physics.world import nominal_inputs


def read_flight(out_dir: Path, index: int) -> tuple[CampaignSpec, dict[str, Any]]:
    """The campaign's spec (from its manifest) and flight ``index``'s results row;
    StoreError naming what is missing."""
    manifest_path = out_dir / MANIFEST
    try:
        manifest = json.loads(manifest_path.read_text(encoding="utf-8"))
        spec = CampaignSpec.model_validate(manifest["spec"])
    except (OSError, ValueError, KeyError, ValidationError) as exc:
        raise StoreError(f"{out_dir} is not a campaign results directory "
                         f"(cannot read {manifest_path}: {exc})") from exc
    path = part_path(out_dir, index)
    if not path.is_file():
        raise StoreError(f"flight {index} has no results in {out_dir} (no {path.name}; the "
                         f"campaign has {manifest.get('flights')} flights)")
    rows = pq.read_table(path).to_pylist()
    if len(rows) != 1:
        raise StoreError(f"{path} holds {len(rows)} rows, not one flight")
    return spec, rows[0]


def flight_configuration(spec: CampaignSpec, row: Mapping[str, Any]) -> dict[str, float | int]:
    """The flight's parameters: its params-section values, every SIM_ world value, SIM_SEED
    and the effects (module docstring)."""
    flights = spec.flights
    world = nominal_inputs(SimConfig())
    for section in SECTIONS:
        for column, dist in getattr(flights, section):
            if dist is not None:
                world[column] = float(row[column])
    out: dict[str, float | int] = {name: row[name] for name in flights.params}
    out.update(world_param_values(world, flights.effects.model_dump(), int(row["seed"])))
    return out


def configuration_text(values: Mapping[str, float | int], model: VehicleModel) -> str:
    """``values`` as a QGC ``.params`` file, typed by the flight software's definitions."""
    return params_file_text(values, ParameterStore(model))
