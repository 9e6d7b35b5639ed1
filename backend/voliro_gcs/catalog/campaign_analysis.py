"""A registered campaign's statistics for the Campaigns page: per-metric histograms, the
sensitivity of each metric to each input (Spearman rank correlation) and the Pareto front of
two objectives.

Flights whose status carries no metrics (``error``, ``worker_died``) and metrics that are
missing (NaN in the Parquet row: a flight without samples) are counted apart, never binned.
The Pareto front is voliro_core.analysis.pareto's (the same as `voliro-sim campaign report`),
over the flights with status ``ok`` (a crashed flight is no trade-off).
"""

from __future__ import annotations

import math
import warnings
from typing import Literal

import numpy as np
from pydantic import BaseModel, Field
from voliro_core.analysis.pareto import OBJECTIVES, pareto_axes, pareto_front

from voliro_gcs.catalog.campaigns import NO_METRICS, CampaignDetail, CampaignFlight

MAX_BINS = 30  # numpy's "auto" rule grows with n; more bars than this are unreadable
MIN_SPEARMAN_N = 3  # below three pairs a rank correlation says nothing (and has no p-value)
PARETO_STATUS = "ok"


class Histogram(BaseModel):
    metric: str
    edges: list[float] = Field(description="bin edges, len(counts) + 1; empty when n is 0")
    counts: list[int]
    n: int = Field(description="flights binned (a finite value)")
    missing: int = Field(description="finished flights without a value (NaN, or failed)")


class Sensitivity(BaseModel):
    """Spearman's rho of one metric against one input over the flights that have both."""

    input: str
    metric: str
    n: int
    rho: float | None = None
    p_value: float | None = None
    note: str | None = Field(default=None, description="why rho is absent, when it is")


class ParetoPoint(BaseModel):
    index: int
    x: float
    y: float
    front: bool


class ParetoFront(BaseModel):
    x: str
    y: str
    x_sense: Literal["min", "max"]
    y_sense: Literal["min", "max"]
    points: list[ParetoPoint] = Field(description="every ok flight with both objectives")
    front: list[int] = Field(description="the non-dominated flights' indices, sorted by x")
    note: str | None = None


class CampaignAnalysis(BaseModel):
    """docs/api.md CampaignAnalysis."""

    campaign_id: str
    flights_done: int
    flights_planned: int
    inputs: list[str]
    metrics: list[str]
    histograms: list[Histogram]
    sensitivity: list[Sensitivity]
    pareto: ParetoFront


def _finite(v: float | None) -> bool:
    return v is not None and math.isfinite(v)


def _with_metrics(flights: list[CampaignFlight]) -> list[CampaignFlight]:
    return [f for f in flights if f.status not in NO_METRICS]


def histogram(flights: list[CampaignFlight], metric: str) -> Histogram:
    """Bins from the data (numpy's "auto" rule, at most MAX_BINS)."""
    values = np.array([v for f in _with_metrics(flights)
                       if _finite(v := f.metrics.get(metric))], dtype=float)
    missing = len(flights) - len(values)
    if values.size == 0:
        return Histogram(metric=metric, edges=[], counts=[], n=0, missing=missing)
    edges = np.histogram_bin_edges(values, bins="auto")
    if len(edges) - 1 > MAX_BINS:
        edges = np.histogram_bin_edges(values, bins=MAX_BINS)
    counts, edges = np.histogram(values, bins=edges)
    return Histogram(metric=metric, edges=edges.tolist(), counts=counts.tolist(),
                     n=int(values.size), missing=missing)


def sensitivity(flights: list[CampaignFlight], inp: str, metric: str) -> Sensitivity:
    from scipy.stats import spearmanr  # on first use: scipy's import is slow

    pairs = [(x, y) for f in _with_metrics(flights)
             if _finite(x := f.inputs.get(inp)) and _finite(y := f.metrics.get(metric))]
    n = len(pairs)
    out = Sensitivity(input=inp, metric=metric, n=n)
    if n < MIN_SPEARMAN_N:
        out.note = f"too few flights (n = {n}, needs {MIN_SPEARMAN_N})"
        return out
    xs, ys = zip(*pairs, strict=True)
    if len(set(xs)) == 1:
        out.note = "the input is constant"
        return out
    if len(set(ys)) == 1:
        out.note = "the metric is constant"
        return out
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # small-n accuracy warnings: the p-value says it
        result = spearmanr(xs, ys)
    rho, p = float(result.statistic), float(result.pvalue)
    out.rho = rho if math.isfinite(rho) else None
    out.p_value = p if math.isfinite(p) else None
    return out


def pareto(flights: list[CampaignFlight], objectives: list[str]) -> ParetoFront:
    x, y = pareto_axes(objectives)
    senses = (OBJECTIVES.get(x, "min"), OBJECTIVES.get(y, "min"))
    pts = [(f.index, a, b) for f in flights if f.status == PARETO_STATUS
           if (a := f.metrics.get(x)) is not None and (b := f.metrics.get(y)) is not None
           and math.isfinite(a) and math.isfinite(b)]
    front = [i for i, _, _ in pareto_front(pts, senses)]
    on = set(front)
    note = None if pts else f"no ok flight has both {x} and {y} yet"
    return ParetoFront(x=x, y=y, x_sense=senses[0], y_sense=senses[1], front=front, note=note,
                       points=[ParetoPoint(index=i, x=a, y=b, front=i in on)
                               for i, a, b in pts])


def analyse(detail: CampaignDetail) -> CampaignAnalysis:
    flights = detail.flights
    return CampaignAnalysis(
        campaign_id=detail.id, flights_done=detail.flights_done,
        flights_planned=detail.flights_planned, inputs=detail.inputs, metrics=detail.metrics,
        histograms=[histogram(flights, m) for m in detail.metrics],
        sensitivity=[sensitivity(flights, i, m) for i in detail.inputs for m in detail.metrics],
        pareto=pareto(flights, detail.objectives))
