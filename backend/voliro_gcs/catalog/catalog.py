"""FlightCatalog: the index of recorded flights and their summary metrics (SQLAlchemy 2.0).

SQLite in the data directory by default; any SQLAlchemy URL (PostgreSQL for a shared
deployment) works. One row per MCAP file; the API's FlightSummary (docs/api.md) is the public
view of a row. Every change is one transaction; ``delete`` removes the file and the row
together or neither.

The same on SQLite and PostgreSQL (both run by the test suites): times are stored in UTC and
read back as UTC whatever the database's zone; strings are unbounded (``Text``) and sizes 64-bit
(PostgreSQL enforces ``VARCHAR(n)`` and 32-bit ``INTEGER``, SQLite does not); a duplicate id is
the same ``ValueError`` whichever of two writers commits second. Columns added or widened since a
catalog was created are upgraded in place on open (``_upgrade_schema``).

Paths: with a ``root`` (the ground station's data directory) a file inside it is stored
relative to it, so a data directory moved or restored elsewhere keeps working; other files,
and rows written before, hold absolute paths.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel
from sqlalchemy import (
    BigInteger,
    DateTime,
    Float,
    String,
    Text,
    create_engine,
    inspect,
    select,
    text,
)
from sqlalchemy.engine import Engine, make_url
from sqlalchemy.exc import IntegrityError
from sqlalchemy.orm import DeclarativeBase, Mapped, Session, mapped_column
from sqlalchemy.pool import StaticPool

# "error": the recording ended on a write error (disk full, ...) or its file is not an MCAP;
# what was written is kept (docs/operations.md).
FlightStatus = Literal["recording", "complete", "recovered", "error"]
STATUSES: tuple[str, ...] = ("recording", "complete", "recovered", "error")
# Where a flight came from: recorded over the link, or imported from the vehicle's ULog.
FlightSource = Literal["recorded", "ulog"]
SOURCES: tuple[str, ...] = ("recorded", "ulog")


class FlightNotFoundError(KeyError):
    """No flight with this id in the catalog."""

    def __str__(self) -> str:
        return f"no flight {self.args[0]!r} in the catalog"


class Base(DeclarativeBase):
    pass


class FlightRow(Base):
    __tablename__ = "flights"

    id: Mapped[str] = mapped_column(String(64), primary_key=True)
    path: Mapped[str] = mapped_column(Text)
    started_at: Mapped[dt.datetime] = mapped_column(DateTime(timezone=True))
    status: Mapped[str] = mapped_column(String(16), default="recording")
    duration_s: Mapped[float | None] = mapped_column(Float, nullable=True)
    trajectory: Mapped[str | None] = mapped_column(Text, nullable=True)
    energy_j: Mapped[float | None] = mapped_column(Float, nullable=True)
    pos_err_max_m: Mapped[float | None] = mapped_column(Float, nullable=True)
    att_err_max_deg: Mapped[float | None] = mapped_column(Float, nullable=True)
    eta_p_mean: Mapped[float | None] = mapped_column(Float, nullable=True)
    eta_f_mean: Mapped[float | None] = mapped_column(Float, nullable=True)
    size_bytes: Mapped[int] = mapped_column(BigInteger, default=0)  # ULog imports reach GBs
    source: Mapped[str] = mapped_column(String(16), default="recorded", server_default="recorded")


class FlightSummary(BaseModel):
    """docs/api.md FlightSummary."""

    id: str
    started_at: dt.datetime
    duration_s: float | None = None
    trajectory: str | None = None
    energy_j: float | None = None
    pos_err_max_m: float | None = None
    att_err_max_deg: float | None = None
    eta_p_mean: float | None = None
    eta_f_mean: float | None = None
    size_bytes: int = 0
    status: FlightStatus = "recording"
    source: FlightSource = "recorded"


SUMMARY_FIELDS = (
    "duration_s", "trajectory", "energy_j", "pos_err_max_m", "att_err_max_deg",
    "eta_p_mean", "eta_f_mean", "size_bytes", "status", "source",
)  # fmt: skip


def _to_summary(row: FlightRow) -> FlightSummary:
    started = row.started_at
    if started.tzinfo is None:  # SQLite drops the zone; we store UTC
        started = started.replace(tzinfo=dt.UTC)
    else:  # PostgreSQL answers in the session's zone
        started = started.astimezone(dt.UTC)
    return FlightSummary(
        id=row.id,
        started_at=started,
        duration_s=row.duration_s,
        trajectory=row.trajectory,
        energy_j=row.energy_j,
        pos_err_max_m=row.pos_err_max_m,
        att_err_max_deg=row.att_err_max_deg,
        eta_p_mean=row.eta_p_mean,
        eta_f_mean=row.eta_f_mean,
        size_bytes=row.size_bytes,
        status=row.status,  # type: ignore[arg-type]
        source=row.source or "recorded",  # type: ignore[arg-type]
    )


class FlightCatalog:
    """Add, update, list, get and delete flights. Thread-safe: one session per call."""

    def __init__(self, url: str, root: str | Path | None = None) -> None:
        self.url = url
        self.root = Path(root).resolve() if root is not None else None
        self._engine: Engine = _make_engine(url)
        Base.metadata.create_all(self._engine)
        _upgrade_schema(self._engine)
        from voliro_gcs.catalog.campaigns import CampaignCatalog  # its tables use this Base

        self.campaigns = CampaignCatalog(self._engine)  # simulation campaigns, same database

    def _stored(self, path: str | Path) -> str:
        full = Path(path).resolve()
        if self.root is not None and full.is_relative_to(self.root):
            return full.relative_to(self.root).as_posix()
        return str(full)

    def _full(self, stored: str) -> Path:
        path = Path(stored)
        if path.is_absolute():
            return path
        if self.root is None:
            raise ValueError(f"catalog path {stored!r} is relative, but the catalog has no root")
        return self.root / path

    def close(self) -> None:
        self._engine.dispose()

    @contextlib.contextmanager
    def _session(self) -> Iterator[Session]:
        with Session(self._engine, expire_on_commit=False) as session, session.begin():
            yield session

    def add(
        self, flight_id: str, path: str | Path, started_at: dt.datetime, **fields: Any
    ) -> FlightSummary:
        _check_fields(fields)
        row = FlightRow(id=flight_id, path=self._stored(path), started_at=_utc(started_at))
        row.status = "recording"
        row.size_bytes = 0
        row.source = "recorded"
        for key, value in fields.items():
            setattr(row, key, value)
        duplicate = ValueError(f"flight {flight_id!r} is already in the catalog")
        try:
            with self._session() as s:
                if s.get(FlightRow, flight_id) is not None:
                    raise duplicate
                s.add(row)
        except IntegrityError as e:  # another writer added it between the check and the commit
            raise duplicate from e
        return _to_summary(row)

    def update(self, flight_id: str, **fields: Any) -> FlightSummary:
        _check_fields(fields)
        with self._session() as s:
            row = s.get(FlightRow, flight_id)
            if row is None:
                raise FlightNotFoundError(flight_id)
            for key, value in fields.items():
                setattr(row, key, value)
        return _to_summary(row)

    def get(self, flight_id: str) -> FlightSummary | None:
        """The flight's summary, None if the catalog has no such flight."""
        with self._session() as s:
            row = s.get(FlightRow, flight_id)
            return None if row is None else _to_summary(row)

    def path_of(self, flight_id: str) -> Path:
        with self._session() as s:
            row = s.get(FlightRow, flight_id)
            if row is None:
                raise FlightNotFoundError(flight_id)
            return self._full(row.path)

    def list(self, status: str | None = None) -> list[FlightSummary]:
        """All flights, newest first (optionally only those with ``status``)."""
        with self._session() as s:
            query = select(FlightRow).order_by(FlightRow.started_at.desc(), FlightRow.id.desc())
            if status is not None:
                query = query.where(FlightRow.status == status)
            return [_to_summary(r) for r in s.scalars(query)]

    def known_paths(self) -> set[Path]:
        with self._session() as s:
            return {self._full(p).resolve() for p in s.scalars(select(FlightRow.path))}

    def delete(self, flight_id: str) -> None:
        """Remove the flight's row and its file, both or neither.

        The file is first renamed aside; if the row cannot be deleted it is renamed back.
        """
        path: Path | None = None
        aside: Path | None = None
        imported = False
        try:
            with self._session() as s:
                row = s.get(FlightRow, flight_id)
                if row is None:
                    raise FlightNotFoundError(flight_id)
                if row.status == "recording":
                    raise ValueError(f"flight {flight_id!r} is still being recorded; stop it first")
                path = self._full(row.path)
                imported = row.source == "ulog"
                if path.exists():
                    aside = path.with_name(path.name + ".deleting")
                    os.replace(path, aside)
                s.delete(row)
        except Exception:
            if aside is not None and path is not None:
                os.replace(aside, path)  # the row is still there: so is the file
            raise
        if aside is not None:
            with contextlib.suppress(FileNotFoundError):
                aside.unlink()
        if imported and path is not None:  # the original ULog kept beside an imported flight
            with contextlib.suppress(FileNotFoundError):
                path.with_suffix(".ulg").unlink()


def _check_fields(fields: dict[str, Any]) -> None:
    unknown = sorted(set(fields) - set(SUMMARY_FIELDS))
    if unknown:
        raise ValueError(f"unknown flight field {unknown[0]!r}; known: {', '.join(SUMMARY_FIELDS)}")
    source = fields.get("source")
    if source is not None and source not in SOURCES:
        raise ValueError(f"flight source {source!r} is not one of {', '.join(SOURCES)}")
    status = fields.get("status")
    if status is not None and status not in STATUSES:
        raise ValueError(f"flight status {status!r} is not one of {', '.join(STATUSES)}")


def _utc(when: dt.datetime) -> dt.datetime:
    """``when`` in UTC (a naive time is taken as UTC): SQLite keeps only the wall time, so a
    time stored with another offset would come back shifted."""
    if when.tzinfo is None:
        return when.replace(tzinfo=dt.UTC)
    return when.astimezone(dt.UTC)


def _upgrade_schema(engine: Engine) -> None:
    """Columns added or widened since a catalog was created, so an older data directory or
    database keeps working without a migration tool: ``source`` (with its default), and on
    PostgreSQL ``size_bytes`` 32 -> 64 bit and ``path``/``trajectory`` VARCHAR(n) -> TEXT
    (SQLite stores any integer and string whatever the declared type)."""
    columns = {c["name"]: c["type"] for c in inspect(engine).get_columns(FlightRow.__tablename__)}
    with engine.begin() as conn:
        if "source" not in columns:
            conn.execute(
                text("ALTER TABLE flights ADD COLUMN source VARCHAR(16) DEFAULT 'recorded'")
            )
        if engine.dialect.name != "postgresql":
            return
        if not isinstance(columns["size_bytes"], BigInteger):
            conn.execute(text("ALTER TABLE flights ALTER COLUMN size_bytes TYPE BIGINT"))
        for name in ("path", "trajectory"):
            if not isinstance(columns[name], Text):
                conn.execute(text(f"ALTER TABLE flights ALTER COLUMN {name} TYPE TEXT"))


def _make_engine(url: str) -> Engine:
    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite":
        database = parsed.database
        if database and database != ":memory:":
            Path(database).parent.mkdir(parents=True, exist_ok=True)
            return create_engine(url, connect_args={"check_same_thread": False})
        return create_engine(url, connect_args={"check_same_thread": False}, poolclass=StaticPool)
    return create_engine(url, pool_pre_ping=True)
