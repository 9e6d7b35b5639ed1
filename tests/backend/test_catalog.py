"""FlightCatalog CRUD (SQLite through SQLAlchemy) and its all-or-nothing delete."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

import pytest
from voliro_gcs.catalog import FlightCatalog, FlightNotFoundError

T0 = dt.datetime(2026, 12, 13, 8, 0, tzinfo=dt.UTC)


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


def test_catalog_persists_across_instances(tmp_path: Path) -> None:
    url = f"sqlite:///{tmp_path / 'sub' / 'catalog.sqlite'}"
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


def test_catalog_paths_inside_its_root_survive_moving_the_data_directory(tmp_path: Path) -> None:
    old = tmp_path / "old" / "data"
    (old / "flights").mkdir(parents=True)
    outside = tmp_path / "elsewhere.mcap"
    outside.write_bytes(b"x")
    cat = FlightCatalog(f"sqlite:///{old / 'catalog.sqlite'}", root=old)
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
    moved = FlightCatalog(f"sqlite:///{new / 'catalog.sqlite'}", root=new)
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
    rootless = FlightCatalog(f"sqlite:///{new / 'catalog.sqlite'}")
    try:
        with pytest.raises(ValueError, match="relative"):
            rootless.path_of("f1")
    finally:
        rootless.close()
