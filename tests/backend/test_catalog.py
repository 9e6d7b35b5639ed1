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
