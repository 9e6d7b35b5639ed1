"""FlightCatalog CRUD and its all-or-nothing delete, each test on SQLite and on a real
PostgreSQL server (conftest's ``database_url``)."""

from __future__ import annotations

import datetime as dt
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from sqlalchemy import create_engine, inspect, text
from voliro_gcs.catalog import FlightCatalog, FlightNotFoundError

T0 = dt.datetime(2026, 12, 13, 8, 0, tzinfo=dt.UTC)


@pytest.fixture
def catalog(database_url: str) -> Iterator[FlightCatalog]:
    cat = FlightCatalog(database_url)
    yield cat
    cat.close()


def test_catalog_add_get_update_list_round_trip(catalog: Any, tmp_path: Path) -> None:
    catalog.add("f1", tmp_path / "f1.mcap", T0)
    catalog.add("f2", tmp_path / "f2.mcap", T0 + dt.timedelta(minutes=5), trajectory="hover")
    got = catalog.get("f1")
    assert got.status == "recording" and got.started_at == T0 and got.energy_j is None
    updated = catalog.update(
        "f1", status="complete", energy_j=1234.5, eta_p_mean=0.9, size_bytes=10
    )
    assert (updated.status, updated.energy_j, updated.size_bytes) == ("complete", 1234.5, 10)
    assert catalog.get("f1").eta_p_mean == 0.9
    assert [f.id for f in catalog.list()] == ["f2", "f1"]  # newest first
    assert [f.id for f in catalog.list(status="complete")] == ["f1"]
    assert catalog.path_of("f2") == (tmp_path / "f2.mcap").resolve()
    assert catalog.get("nope") is None


def test_catalog_persists_across_instances(database_url: str, tmp_path: Path) -> None:
    url = database_url
    a = FlightCatalog(url)
    a.add("f1", tmp_path / "f1.mcap", T0, trajectory="paper-flip")
    a.close()
    b = FlightCatalog(url)
    assert b.get("f1").trajectory == "paper-flip"
    b.close()


def test_catalog_rejects_duplicates_unknown_fields_and_bad_status(
    catalog: Any, tmp_path: Path
) -> None:
    catalog.add("f1", tmp_path / "f1.mcap", T0)
    with pytest.raises(ValueError, match="already in the catalog"):
        catalog.add("f1", tmp_path / "f1.mcap", T0)
    with pytest.raises(ValueError, match="unknown flight field 'colour'"):
        catalog.update("f1", colour="red")
    with pytest.raises(ValueError, match="status 'flying'"):
        catalog.update("f1", status="flying")
    with pytest.raises(FlightNotFoundError, match="no flight 'zz'"):
        catalog.update("zz", energy_j=1.0)


def test_catalog_delete_removes_row_and_file(catalog: Any, tmp_path: Path) -> None:
    path = tmp_path / "f1.mcap"
    path.write_bytes(b"mcap")
    catalog.add("f1", path, T0)
    with pytest.raises(ValueError, match="still being recorded"):
        catalog.delete("f1")
    assert path.exists()
    catalog.update("f1", status="complete")
    catalog.delete("f1")
    assert catalog.get("f1") is None and not path.exists()
    assert not list(tmp_path.glob("*.deleting"))
    with pytest.raises(FlightNotFoundError):
        catalog.delete("f1")


def test_catalog_delete_failure_keeps_file_and_row(
    catalog: Any, tmp_path: Path, monkeypatch: Any
) -> None:
    path = tmp_path / "f1.mcap"
    path.write_bytes(b"mcap")
    catalog.add("f1", path, T0, status="complete")

    from sqlalchemy.orm import Session

    def broken_delete(self: Session, row: object) -> None:
        raise RuntimeError("database went away")

    monkeypatch.setattr(Session, "delete", broken_delete)
    with pytest.raises(RuntimeError, match="went away"):
        catalog.delete("f1")
    monkeypatch.undo()
    assert path.read_bytes() == b"mcap" and catalog.get("f1") is not None


def test_catalog_in_memory_url_works(tmp_path: Path) -> None:
    cat = FlightCatalog("sqlite://")
    cat.add("f1", tmp_path / "x.mcap", T0)
    assert cat.get("f1") is not None
    cat.close()


def test_catalog_paths_inside_its_root_survive_moving_the_data_directory(
    database_url: str, tmp_path: Path
) -> None:
    """The files move; the database (a SQLite file moved with them, or a PostgreSQL server
    that stays where it is) keeps rows relative to the data directory."""
    old = tmp_path / "old" / "data"
    (old / "flights").mkdir(parents=True)
    outside = tmp_path / "elsewhere.mcap"
    outside.write_bytes(b"x")
    sqlite = database_url.startswith("sqlite")

    def url_in(data: Path) -> str:
        return f"sqlite:///{data / 'catalog.sqlite'}" if sqlite else database_url

    cat = FlightCatalog(url_in(old), root=old)
    (old / "flights" / "f1.mcap").write_bytes(b"one")
    (old / "flights" / "f2.mcap").write_bytes(b"two")
    cat.add("f1", old / "flights" / "f1.mcap", T0)
    cat.add("f2", old / "flights" / "f2.mcap", T0)
    cat.add("out", outside, T0)  # outside the root: kept absolute
    for fid in ("f1", "f2", "out"):
        cat.update(fid, status="complete")
    cat.close()
    new = tmp_path / "new" / "data"
    new.parent.mkdir()
    old.rename(new)  # a restore or a new mount point
    moved = FlightCatalog(url_in(new), root=new)
    try:
        assert moved.path_of("f1") == new.resolve() / "flights" / "f1.mcap"
        assert moved.path_of("f1").read_bytes() == b"one"
        assert moved.path_of("out") == outside.resolve()
        assert moved.known_paths() == {
            new.resolve() / "flights" / "f1.mcap",
            new.resolve() / "flights" / "f2.mcap",
            outside.resolve(),
        }
        moved.delete("f2")  # the file at its new place goes with the row
        assert not (new / "flights" / "f2.mcap").exists() and moved.get("f2") is None
    finally:
        moved.close()
    # Without a root a relative row cannot be placed: a clear error, not a wrong path.
    rootless = FlightCatalog(url_in(new))
    try:
        with pytest.raises(ValueError, match="relative"):
            rootless.path_of("f1")
    finally:
        rootless.close()


def test_catalog_times_in_any_zone_come_back_as_the_same_instant_in_utc(catalog: Any) -> None:
    cest = dt.timezone(dt.timedelta(hours=2))
    catalog.add("early", "/flights/early.mcap", dt.datetime(2026, 12, 13, 9, 30, tzinfo=cest))
    catalog.add("late", "/flights/late.mcap", T0)  # 08:00 UTC, after 07:30 UTC
    early = catalog.get("early")
    assert early.started_at == dt.datetime(2026, 12, 13, 7, 30, tzinfo=dt.UTC)
    assert early.started_at.utcoffset() == dt.timedelta(0)
    assert [f.id for f in catalog.list()] == ["late", "early"]  # ordered by instant


def test_catalog_keeps_long_names_and_paths_and_multi_gigabyte_sizes(
    catalog: Any, tmp_path: Path
) -> None:
    name = "sweep-" + "x" * 2000  # a trajectory file name is the user's
    deep = tmp_path.joinpath(*(["d" * 100] * 15), "f.mcap")  # past VARCHAR(1024)
    catalog.add("big", deep, T0, trajectory=name)
    five_gib = 5 * 1024**3  # a long ULog import; beyond a 32-bit INTEGER
    catalog.update("big", size_bytes=five_gib, status="complete")
    got = catalog.get("big")
    assert (got.trajectory, got.size_bytes) == (name, five_gib)
    assert catalog.path_of("big") == deep.resolve()


def test_catalog_duplicate_added_by_two_writers_at_once_is_one_value_error(
    database_url: str, tmp_path: Path
) -> None:
    """Two catalogs on one database (two ground-station processes on a shared PostgreSQL)
    add the same id at once: one wins, the other gets the duplicate error, not a driver
    exception."""
    cats = [FlightCatalog(database_url) for _ in range(2)]
    barrier = threading.Barrier(2)
    outcomes: list[str] = []

    def add(cat: FlightCatalog) -> None:
        barrier.wait()
        try:
            cat.add("same", tmp_path / "same.mcap", T0)
            outcomes.append("added")
        except ValueError as e:
            outcomes.append(str(e))

    try:
        threads = [threading.Thread(target=add, args=(c,)) for c in cats]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60.0)
        assert sorted(outcomes) == ["added", "flight 'same' is already in the catalog"]
        assert [f.id for f in cats[0].list()] == ["same"]
    finally:
        for c in cats:
            c.close()


def test_catalog_opening_an_older_schema_adds_and_widens_its_columns(
    database_url: str, tmp_path: Path
) -> None:
    """A catalog created before ``source`` existed, with the first release's VARCHAR(n) and
    32-bit INTEGER columns, is upgraded on open and keeps its rows."""
    engine = create_engine(database_url)
    if database_url.startswith("sqlite"):
        (tmp_path / "db").mkdir(exist_ok=True)
    with engine.begin() as conn:
        conn.execute(text(
            "CREATE TABLE flights (id VARCHAR(64) PRIMARY KEY, path VARCHAR(1024) NOT NULL,"
            " started_at TIMESTAMP WITH TIME ZONE NOT NULL, status VARCHAR(16) NOT NULL,"
            " duration_s FLOAT, trajectory VARCHAR(256), energy_j FLOAT, pos_err_max_m FLOAT,"
            " att_err_max_deg FLOAT, eta_p_mean FLOAT, eta_f_mean FLOAT,"
            " size_bytes INTEGER NOT NULL)"
        ))
        conn.execute(text(
            "INSERT INTO flights (id, path, started_at, status, size_bytes)"
            " VALUES ('old', '/flights/old.mcap', '2026-12-01 10:00:00+00:00', 'complete', 7)"
        ))
    engine.dispose()
    cat = FlightCatalog(database_url)
    try:
        old = cat.get("old")
        assert old is not None and old.source == "recorded" and old.size_bytes == 7
        assert old.started_at == dt.datetime(2026, 12, 1, 10, 0, tzinfo=dt.UTC)
        cat.update("old", size_bytes=5 * 1024**3, trajectory="t" * 300)
        assert cat.get("old").size_bytes == 5 * 1024**3
        columns = {c["name"] for c in inspect(cat._engine).get_columns("flights")}
        assert "source" in columns
    finally:
        cat.close()
