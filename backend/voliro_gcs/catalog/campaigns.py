"""Simulation campaigns in the flight catalog: one row per campaign (its spec hash, flight
counts by status, per-metric summary) and one per flight (inputs, metrics, outcome).

A campaign's id is its spec hash: flights are deterministic per (spec, index), so two
results directories of the same spec are the same campaign. Registering again replaces the
campaign's rows in one transaction (a resumed campaign gains its new flights). Inputs and
metrics vary by spec, so a flight keeps them as JSON objects keyed by column name; the
column lists are on the campaign, so a client can plot any metric against any input or two
objectives as a Pareto front without knowing the spec.
"""

from __future__ import annotations

import datetime as dt
import statistics
from typing import Any

from pydantic import BaseModel
from sqlalchemy import JSON, BigInteger, DateTime, ForeignKey, Integer, String, Text, delete, select
from sqlalchemy.engine import Engine
from sqlalchemy.orm import Mapped, Session, mapped_column

from voliro_gcs.catalog.campaign_files import CampaignData, CampaignFlightData
from voliro_gcs.catalog.catalog import Base

# Outcomes without metrics (runner.FAILED in voliro_sim): left out of the summary statistics.
NO_METRICS = ("error", "worker_died")


class CampaignNotFoundError(KeyError):
    def __str__(self) -> str:
        return f"no campaign {self.args[0]!r} in the catalog"


class CampaignRow(Base):
    __tablename__ = "campaigns"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)  # the spec hash
    name: Mapped[str] = mapped_column(Text)
    path: Mapped[str] = mapped_column(Text)
    registered_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))
    flights_planned: Mapped[int] = mapped_column(Integer)
    flights_done: Mapped[int] = mapped_column(Integer)
    status_counts: Mapped[dict[str, int]] = mapped_column(JSON)
    objectives: Mapped[list[str]] = mapped_column(JSON)
    inputs: Mapped[list[str]] = mapped_column(JSON)
    metrics: Mapped[list[str]] = mapped_column(JSON)
    summary: Mapped[dict[str, Any]] = mapped_column(JSON)
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)


class CampaignFlightRow(Base):
    __tablename__ = "campaign_flights"

    campaign_id: Mapped[str] = mapped_column(
        String(64), ForeignKey("campaigns.id", ondelete="CASCADE"), primary_key=True)
    index: Mapped[int] = mapped_column(Integer, primary_key=True)
    trajectory: Mapped[str] = mapped_column(Text)
    seed: Mapped[int] = mapped_column(BigInteger)
    status: Mapped[str] = mapped_column(String(16))
    failure: Mapped[str | None] = mapped_column(Text, nullable=True)
    inputs: Mapped[dict[str, float | None]] = mapped_column(JSON)
    metrics: Mapped[dict[str, float | None]] = mapped_column(JSON)


class MetricSummary(BaseModel):
    """Over the flights that have the metric (finite, and not ``error``/``worker_died``)."""

    n: int
    mean: float | None = None
    min: float | None = None
    p50: float | None = None
    max: float | None = None


class CampaignSummary(BaseModel):
    """docs/api.md CampaignSummary."""

    id: str
    name: str
    path: str
    registered_at: dt.datetime
    flights_planned: int
    flights_done: int
    status_counts: dict[str, int]
    objectives: list[str]
    inputs: list[str]
    metrics: list[str]
    summary: dict[str, MetricSummary]


class CampaignFlight(BaseModel):
    index: int
    trajectory: str
    seed: int
    status: str
    failure: str | None = None
    inputs: dict[str, float | None]
    metrics: dict[str, float | None]


class CampaignDetail(CampaignSummary):
    spec: dict[str, Any]
    flights: list[CampaignFlight]


def metric_summary(flights: list[CampaignFlightData], metric: str) -> MetricSummary:
    values = [v for f in flights if f.status not in NO_METRICS
              if (v := f.metrics.get(metric)) is not None]
    if not values:
        return MetricSummary(n=0)
    return MetricSummary(n=len(values), mean=statistics.fmean(values), min=min(values),
                         p50=statistics.median(values), max=max(values))


def _summary(row: CampaignRow) -> CampaignSummary:
    registered = row.registered_at
    registered = registered.replace(tzinfo=dt.UTC) if registered.tzinfo is None \
        else registered.astimezone(dt.UTC)  # SQLite drops the zone; we store UTC
    return CampaignSummary(
        id=row.id, name=row.name, path=row.path, registered_at=registered,
        flights_planned=row.flights_planned, flights_done=row.flights_done,
        status_counts=row.status_counts, objectives=row.objectives, inputs=row.inputs,
        metrics=row.metrics,
        summary={k: MetricSummary.model_validate(v) for k, v in row.summary.items()})


class CampaignCatalog:
    """Register, list and get campaigns, on the flight catalog's database (one session per
    call, so thread-safe as FlightCatalog)."""

    def __init__(self, engine: Engine) -> None:
        self._engine = engine
        tables = [CampaignRow.__table__, CampaignFlightRow.__table__]
        Base.metadata.create_all(engine, tables=tables)  # type: ignore[arg-type]

    def register(self, data: CampaignData, *, registered_at: dt.datetime | None = None
                 ) -> CampaignSummary:
        """Store the campaign (replacing its rows); ``registered_at`` keeps a refreshed
        campaign's first registration time (the list's order), else now."""
        counts: dict[str, int] = {}
        for f in data.flights:
            counts[f.status] = counts.get(f.status, 0) + 1
        row = CampaignRow(
            id=data.spec_hash, name=data.name, path=str(data.path),
            registered_at=registered_at or dt.datetime.now(dt.UTC),
            flights_planned=data.flights_planned,
            flights_done=len(data.flights), status_counts=counts, objectives=data.objectives,
            inputs=data.inputs, metrics=data.metrics,
            summary={m: metric_summary(data.flights, m).model_dump() for m in data.metrics},
            spec=data.spec)
        with Session(self._engine, expire_on_commit=False) as s, s.begin():
            s.execute(delete(CampaignFlightRow).where(CampaignFlightRow.campaign_id == row.id))
            s.execute(delete(CampaignRow).where(CampaignRow.id == row.id))
            s.flush()
            s.add(row)
            s.flush()  # the campaign before its flights (foreign key)
            s.add_all(CampaignFlightRow(
                campaign_id=row.id, index=f.index, trajectory=f.trajectory, seed=f.seed,
                status=f.status, failure=f.failure, inputs=f.inputs, metrics=f.metrics)
                for f in data.flights)
        return _summary(row)

    def list(self) -> list[CampaignSummary]:
        """All campaigns, the latest registered first."""
        with Session(self._engine) as s:
            query = select(CampaignRow).order_by(CampaignRow.registered_at.desc(),
                                                  CampaignRow.id)
            return [_summary(r) for r in s.scalars(query)]

    def get_summary(self, campaign_id: str) -> CampaignSummary:
        with Session(self._engine) as s:
            row = s.get(CampaignRow, campaign_id)
            if row is None:
                raise CampaignNotFoundError(campaign_id)
            return _summary(row)

    def get(self, campaign_id: str) -> CampaignDetail:
        with Session(self._engine) as s:
            row = s.get(CampaignRow, campaign_id)
            if row is None:
                raise CampaignNotFoundError(campaign_id)
            flights = s.scalars(select(CampaignFlightRow)
                                .where(CampaignFlightRow.campaign_id == campaign_id)
                                .order_by(CampaignFlightRow.index))
            return CampaignDetail(
                **_summary(row).model_dump(), spec=row.spec,
                flights=[CampaignFlight(index=f.index, trajectory=f.trajectory, seed=f.seed,
                                        status=f.status, failure=f.failure, inputs=f.inputs,
                                        metrics=f.metrics) for f in flights])
