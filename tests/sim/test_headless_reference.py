"""Headless flights reproduce the metrics the simulator computed before its control period was
sped up (tests/sim/data/headless_reference.json, written by the code before the speed-up): a
speed-up must not change what is flown. Every metric accumulates every control period (max, RMS,
energy), so a changed step anywhere in estimator, controller, allocation or physics shows."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import pytest
from voliro_core.model import VehicleModel
from voliro_core.trajectory import builtin_trajectory
from voliro_sim.flight.headless import fly_trajectory
from voliro_sim.physics import SimConfig

REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "headless_reference.json").read_text(encoding="utf-8")
)
REL_TOL = 1e-9  # floating-point reassociation only; any change of the flight is far larger


def _config(name: str) -> SimConfig:
    if name == "nominal":
        return SimConfig()
    assert name == "robustness+wind"
    return dataclasses.replace(SimConfig().with_robustness_case(),
                               wind_mean_m_s=(1.0, -0.5, 0.0), wind_gust_std_m_s=0.5)


@pytest.mark.parametrize("flight", REFERENCE["flights"],
                         ids=[f"{f['trajectory']}-{f['config']}" for f in REFERENCE["flights"]])
def test_headless_flight_metrics_match_reference_of_the_unoptimised_loop(
    flight: dict[str, Any],
) -> None:
    result = fly_trajectory(VehicleModel.default(), builtin_trajectory(flight["trajectory"]),
                            _config(flight["config"]), seed=flight["seed"])
    assert result.ok, result.failure
    assert math.isclose(result.sim_time_s, flight["sim_time_s"], rel_tol=REL_TOL)
    for key, want in flight["metrics"].items():
        got = result.metrics[key]
        assert math.isclose(got, want, rel_tol=REL_TOL, abs_tol=1e-12), (key, got, want)
