"""Simulation campaigns: many headless flights over distributions and grids of model errors,
disturbances, seeds and flight-software parameters, on local processes or a Ray cluster, with
results as Parquet (docs/campaigns.md)."""

from voliro_sim.campaign.runner import Progress, run_campaign
from voliro_sim.campaign.sampling import FlightInputs, flight_count, flight_inputs
from voliro_sim.campaign.spec import CampaignSpec, LoadedSpec, SpecError, load_spec, parse_spec

__all__ = [
    "CampaignSpec",
    "FlightInputs",
    "LoadedSpec",
    "Progress",
    "SpecError",
    "flight_count",
    "flight_inputs",
    "load_spec",
    "parse_spec",
    "run_campaign",
]
