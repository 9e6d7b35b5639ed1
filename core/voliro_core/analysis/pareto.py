"""Objectives of a campaign flight and the Pareto front of two of them.

One implementation for both sides: `voliro-sim campaign report` (voliro_sim.campaign.report) and
the ground station's Campaigns page (voliro_gcs.catalog.campaign_analysis) rank the same
metrics the same way.
"""

from __future__ import annotations

import math
from typing import Literal

Sense = Literal["min", "max"]

# The flight metrics (voliro_sim.flight.headless.TrackingMetrics / FlightResult) a campaign may
# optimise or rank by: eta_* are maximised, the rest minimised (crashed as 0/1).
OBJECTIVES: dict[str, Sense] = {
    "pos_err_rms_m": "min", "pos_err_max_m": "min", "att_err_rms_deg": "min",
    "att_err_max_deg": "min", "energy_J": "min", "power_mean_W": "min",
    "eta_P_mean": "max", "eta_f_mean": "max", "crashed": "min",
}
# The Pareto axes when a campaign names no two objectives: tracking against energy.
DEFAULT_PARETO: tuple[str, str] = ("pos_err_rms_m", "energy_J")


def pareto_axes(objectives: list[str]) -> tuple[str, str]:
    """The campaign's two objectives when it has two, else tracking RMS against energy."""
    return (objectives[0], objectives[1]) if len(objectives) == 2 else DEFAULT_PARETO


def pareto_front(points: list[tuple[int, float, float]], senses: tuple[Sense, Sense]
                 ) -> list[tuple[int, float, float]]:
    """The non-dominated (index, a, b) points, sorted by a; senses 'min'/'max' per axis.

    Points with a non-finite coordinate are left out; of points equal on both axes only the
    first (lowest in input order after sorting) is kept.
    """
    sign = tuple(1.0 if s == "min" else -1.0 for s in senses)
    pts = sorted(((i, a, b) for i, a, b in points if math.isfinite(a) and math.isfinite(b)),
                 key=lambda p: (sign[0] * p[1], sign[1] * p[2]))
    front: list[tuple[int, float, float]] = []
    best_b = math.inf
    for p in pts:
        if sign[1] * p[2] < best_b:
            front.append(p)
            best_b = sign[1] * p[2]
    return front
