"""Simulation campaigns registered in the flight catalog, on SQLite and PostgreSQL: a real
campaign written by the `voliro-sim campaign` process, registered through the API and the
`voliro-gcs campaigns` CLI; the summaries checked against DuckDB reading the same Parquet files.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import duckdb
import pyarrow.parquet as pq
import pytest
from _support.campaigns import run_campaign
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port

FLIGHTS = 2
METRIC = "pos_err_rms_m"


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished two-flight campaign of the real simulator (once per module)."""
    folder = tmp_path_factory.mktemp("campaign")
    return run_campaign(
        folder,
        "name: catalog-test\ntrajectories: [short.csv]\nsamples: 1\n"
        "objectives: [pos_err_rms_m, energy_J]\n"
        "flights:\n  model_errors:\n    mass: {uniform: [-0.05, 0.05]}\n"
        "  params:\n    VX_KR: {grid: [150, 250]}\n")


@pytest.fixture
def gcs(tmp_path: Path, database_url: str) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path / "gcs", free_udp_port(),
                                     database_url=database_url))
    server.start()
    yield server
    server.stop()


def _duckdb_rows(folder: Path) -> list[dict[str, Any]]:
    con = duckdb.connect()
    rel = con.sql(f"SELECT * FROM read_parquet('{folder}/flights/*.parquet') ORDER BY index")
    return [dict(zip(rel.columns, row, strict=True)) for row in rel.fetchall()]


def _clean(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def test_campaign_register_api_lists_summary_and_per_flight_rows_as_duckdb_reads_them(
        gcs: GcsServer, campaign_dir: Path) -> None:
    manifest = json.loads((campaign_dir / "campaign.json").read_text())
    rows = _duckdb_rows(campaign_dir)
    with gcs.client() as c:
        assert c.post("/api/campaigns", json={"path": str(campaign_dir)}).status_code == 401
        reply = c.post("/api/campaigns", json={"path": str(campaign_dir)}, headers=AUTH)
        assert reply.status_code == 201, reply.text
        summary = reply.json()
        # Registering again (a resumed campaign) replaces it: still one campaign.
        assert c.post("/api/campaigns", json={"path": str(campaign_dir)},
                      headers=AUTH).status_code == 201
        listed = c.get("/api/campaigns").json()
        detail = c.get(f"/api/campaigns/{summary['id']}").json()
        missing = c.get("/api/campaigns/0123abcd")
    assert summary["id"] == manifest["spec_hash"]
    assert (summary["name"], summary["flights_planned"], summary["flights_done"]) == \
        ("catalog-test", FLIGHTS, FLIGHTS)
    assert summary["status_counts"] == {"ok": FLIGHTS}
    assert summary["objectives"] == ["pos_err_rms_m", "energy_J"]
    assert "VX_KR" in summary["inputs"] and METRIC in summary["metrics"]
    values = [r[METRIC] for r in rows]
    assert summary["summary"][METRIC]["n"] == FLIGHTS
    assert summary["summary"][METRIC]["mean"] == pytest.approx(sum(values) / len(values))
    assert summary["summary"][METRIC]["max"] == max(values)
    assert [c["id"] for c in listed] == [summary["id"]]
    assert detail["spec"]["name"] == "catalog-test"
    assert [f["index"] for f in detail["flights"]] == [r["index"] for r in rows]
    for flight, row in zip(detail["flights"], rows, strict=True):
        assert flight["inputs"] == {k: _clean(row[k]) for k in summary["inputs"]}
        assert flight["metrics"] == {k: _clean(row[k]) for k in summary["metrics"]}
        assert (flight["status"], flight["seed"]) == (row["status"], row["seed"])
    assert missing.status_code == 404
    assert "0123abcd" in missing.json()["detail"]


def _copy(campaign_dir: Path, dest: Path) -> Path:
    shutil.copytree(campaign_dir, dest)
    return dest


def test_campaign_register_refuses_what_is_not_a_campaign_with_422_naming_the_problem(
        gcs: GcsServer, campaign_dir: Path, tmp_path: Path) -> None:
    no_manifest = tmp_path / "empty"
    no_manifest.mkdir()
    old = _copy(campaign_dir, tmp_path / "old")
    manifest = json.loads((old / "campaign.json").read_text())
    del manifest["metrics"]
    (old / "campaign.json").write_text(json.dumps(manifest))
    foreign = _copy(campaign_dir, tmp_path / "foreign")
    part = sorted((foreign / "flights").glob("*.parquet"))[0]
    table = pq.read_table(part)
    column = table.schema.get_field_index("spec_hash")
    pq.write_table(table.set_column(column, "spec_hash", [["f" * 64]]), part)
    broken = _copy(campaign_dir, tmp_path / "broken")
    (broken / "flights" / "flight-000001.parquet").write_bytes(b"not parquet")
    cases = {
        str(tmp_path / "nowhere"): "no such directory",
        str(no_manifest): "has no campaign.json",
        str(old): "has no 'metrics'",
        str(foreign): "belongs to another campaign",
        str(broken): "not a readable Parquet file",
    }
    with gcs.client() as c:
        for path, reason in cases.items():
            reply = c.post("/api/campaigns", json={"path": path}, headers=AUTH)
            assert reply.status_code == 422, (path, reply.text)
            assert reason in reply.json()["detail"], (path, reply.text)
        assert c.post("/api/campaigns", json={}, headers=AUTH).status_code == 422
        assert c.get("/api/campaigns").json() == []  # nothing half-registered


def _gcs_cli(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "voliro_gcs.cli", "campaigns", *args],
                          capture_output=True, text=True, timeout=120, check=False)


def test_campaign_cli_registers_and_lists_a_campaign_in_the_data_directory_catalog(
        campaign_dir: Path, tmp_path: Path, database_url: str) -> None:
    common = ["--data-dir", str(tmp_path / "data"), "--database-url", database_url, "--json"]
    bad = _gcs_cli("register", str(tmp_path), *common)
    assert bad.returncode == 2 and "has no campaign.json" in bad.stderr
    done = _gcs_cli("register", str(campaign_dir), *common)
    assert done.returncode == 0, done.stderr
    registered = json.loads(done.stdout)
    listed = _gcs_cli("list", *common)
    assert listed.returncode == 0, listed.stderr
    assert [c["id"] for c in json.loads(listed.stdout)] == [registered["id"]]
    assert registered["flights_done"] == FLIGHTS
