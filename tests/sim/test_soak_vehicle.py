"""The soak benchmark's vehicle (benchmarks/bench_soak.py): the VoliroX with a larger battery,
because its own does not last the soak's hour of simulated flight. The 2026-12-18 soak run
(10x, idle machine) stopped flying after 9 loops on "Critical battery level!, landing" at
1,198 s of vehicle time (the MCAP's STATUSTEXTs), which the executor could only report as
"vehicle left OFFBOARD mode". Measured in lockstep on the simulator's own battery model."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pytest
from voliro_core.model import VehicleModel
from voliro_core.model.params import VehicleParams
from voliro_sim.flight import FlightMode, Simulator

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import bench_soak

SOAK_S = 3600.0  # the hour of simulated flight
HOVER_Z_M = 1.5
SETTLE_S = 10.0  # take-off and settling, before the drain is measured
MEASURE_S = 30.0


def hover_endurance_to_low_s(vehicle_toml: str) -> float:
    """Vehicle time from take-off until the battery reaches BAT_LOW_THR, hovering in HOLD,
    extrapolated from the drain over ``MEASURE_S`` (the drain only grows as it empties: the
    voltage sags, the current rises, so this is an upper bound of the endurance)."""
    sim = Simulator(VehicleModel(VehicleParams.from_toml(vehicle_toml)))
    sim.run_for(0.05)
    assert sim.arm().accepted
    assert sim.takeoff(HOVER_Z_M).accepted
    sim.run_for(SETTLE_S)
    assert sim.mode == FlightMode.HOLD
    before = sim.battery_remaining
    sim.run_for(MEASURE_S)
    after = sim.battery_remaining
    drain_per_s = (before - after) / MEASURE_S
    assert drain_per_s > 0.0
    low = float(sim.fsw.params.get("BAT_LOW_THR"))
    return SETTLE_S + MEASURE_S + (after - low) / drain_per_s


@pytest.fixture(scope="module")
def default_endurance_s() -> float:
    return hover_endurance_to_low_s(bench_soak.DEFAULT_CONFIG_PATH.read_text(encoding="utf-8"))


def test_voliro_x_battery_does_not_last_the_soak_hour(default_endurance_s: float) -> None:
    assert default_endurance_s < SOAK_S


def test_soak_constant_is_below_the_voliro_x_hover_endurance(default_endurance_s: float) -> None:
    # the loops draw more than hover: the constant must be under hover's figure
    assert default_endurance_s > bench_soak.ENDURANCE_TO_LOW_S


def test_soak_vehicle_battery_lasts_the_hour_with_a_quarter_to_spare() -> None:
    scale = bench_soak.battery_scale(SOAK_S)
    endurance_s = hover_endurance_to_low_s(bench_soak.soak_vehicle_toml(scale))
    assert endurance_s >= 1.25 * SOAK_S


def test_soak_vehicle_differs_from_the_voliro_x_in_battery_capacity_only() -> None:
    base = VehicleParams.from_toml(bench_soak.DEFAULT_CONFIG_PATH.read_text(encoding="utf-8"))
    soak = VehicleParams.from_toml(bench_soak.soak_vehicle_toml(5))
    assert soak.battery.capacity_mah_per_pack == 5 * base.battery.capacity_mah_per_pack
    capacity = base.battery.capacity_mah_per_pack
    restored = dataclasses.replace(
        soak, battery=dataclasses.replace(soak.battery, capacity_mah_per_pack=capacity)
    )
    assert repr(restored) == repr(base)  # the same vehicle otherwise
