"""The flights of a campaign: grid point and random draws of flight ``index``.

Flights are enumerated in mixed radix over (trajectory, seed grid, every grid input, sample),
the sample fastest. Each flight's random draws come from its own generator,
``SeedSequence(entropy=spec hash, spawn_key=(index,))``, so a flight's inputs depend on the
spec's content and its index only: the same flight in a rerun, a resumed campaign, another
worker or a Ray node gets the same inputs and, the simulator being deterministic per seed,
the same metrics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from voliro_sim.campaign.spec import Dist, LoadedSpec

SECTIONS = ("model_errors", "disturbances", "sensors")


@dataclass(frozen=True)
class FlightInputs:
    index: int
    trajectory: str
    seed: int
    values: dict[str, float]  # column name (the spec key; parameters by name) -> value

    def as_row(self) -> dict[str, Any]:
        return {"index": self.index, "trajectory": self.trajectory, "seed": self.seed,
                **self.values}


def inputs_of(loaded: LoadedSpec) -> list[tuple[str, str, Dist]]:
    """(section, column, distribution) of every input the spec sets, in a fixed order."""
    out: list[tuple[str, str, Dist]] = []
    flights = loaded.spec.flights
    for section in SECTIONS:
        for key, dist in getattr(flights, section):
            if dist is not None:
                out.append((section, key, dist))
    for name in sorted(flights.params):
        out.append(("params", name, flights.params[name]))
    return out


def _axes(loaded: LoadedSpec) -> list[tuple[str, list[Any]]]:
    spec = loaded.spec
    axes: list[tuple[str, list[Any]]] = [("trajectory", list(spec.trajectories))]
    if spec.seeds is not None:
        axes.append(("seed", list(spec.seeds)))
    for _, column, dist in inputs_of(loaded):
        if dist.grid is not None:
            axes.append((column, list(dist.grid)))
    axes.append(("sample", list(range(spec.samples))))
    return axes


def flight_count(loaded: LoadedSpec) -> int:
    return math.prod(len(values) for _, values in _axes(loaded))


def _draw(dist: Dist, rng: np.random.Generator) -> float:
    if dist.value is not None:
        return dist.value
    if dist.uniform is not None:
        return float(rng.uniform(*dist.uniform))
    assert dist.normal is not None
    lo, hi = dist.support()
    return float(np.clip(rng.normal(dist.normal.mean, dist.normal.std), lo, hi))


def flight_inputs(loaded: LoadedSpec, index: int) -> FlightInputs:
    """The inputs of flight ``index`` (0 <= index < flight_count)."""
    n = flight_count(loaded)
    if not 0 <= index < n:
        raise IndexError(f"flight {index} out of range: the campaign has {n} flights")
    point: dict[str, Any] = {}
    rest = index
    for name, axis in reversed(_axes(loaded)):
        rest, digit = divmod(rest, len(axis))
        point[name] = axis[digit]
    rng = np.random.default_rng(np.random.SeedSequence(entropy=int(loaded.hash, 16),
                                                       spawn_key=(index,)))
    values: dict[str, float] = {}
    for _, column, dist in inputs_of(loaded):
        values[column] = float(point[column]) if dist.grid is not None else _draw(dist, rng)
    # The sim's noise/gust seed: from the seed grid, else drawn after the inputs.
    seed = int(point["seed"]) if "seed" in point else int(rng.integers(0, 2**31 - 1))
    return FlightInputs(index, point["trajectory"], seed, values)
