"""The Campaigns page's API on a real campaign of the real simulator, through a real uvicorn:
progress of a campaign registered while it runs, the analysis (histograms, Spearman matrix,
Pareto front) checked against numpy, scipy and a brute-force dominance check over the rows
DuckDB reads from the same Parquet files, and the fly endpoint's refusals (no vehicle, an
armed vehicle, a PX4 without the SIM_ parameters, unknown campaign or flight, a missing
trajectory file). The fly endpoint against a real `voliro-sim run`: tests/sim/test_campaign_fly.py.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import duckdb
import numpy as np
import pytest
from _support.campaigns import run_campaign
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from scipy.stats import spearmanr

FLIGHTS = 4
TRACKING, ENERGY = "pos_err_rms_m", "energy_J"


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished four-flight campaign: two sampled mass errors x a grid of two k_R."""
    folder = tmp_path_factory.mktemp("campaign")
    return run_campaign(
        folder,
        "name: page-test\ntrajectories: [short.csv]\nsamples: 2\n"
        "objectives: [pos_err_rms_m, energy_J]\n"
        "flights:\n  model_errors:\n    mass: {uniform: [-0.05, 0.05]}\n"
        "  disturbances:\n    wind_e_m_s: 0.5\n"
        "  params:\n    VX_KR: {grid: [150, 250]}\n")


def _server(tmp_path: Path, link_port: int, **overrides: Any) -> GcsServer:
    return GcsServer(make_settings(tmp_path / "gcs", link_port, **overrides)).start()


@pytest.fixture
def gcs(tmp_path: Path, database_url: str) -> Iterator[GcsServer]:
    server = _server(tmp_path, free_udp_port(), database_url=database_url)
    yield server
    server.stop()


def _rows(folder: Path) -> list[dict[str, Any]]:
    rel = duckdb.sql(f"SELECT * FROM read_parquet('{folder}/flights/*.parquet') ORDER BY index")
    return [dict(zip(rel.columns, row, strict=True)) for row in rel.fetchall()]


def _register(c: Any, folder: Path) -> dict[str, Any]:
    reply = c.post("/api/campaigns", json={"path": str(folder)}, headers=AUTH)
    assert reply.status_code == 201, reply.text
    body: dict[str, Any] = reply.json()
    return body


def test_campaign_registered_while_running_advances_on_get_and_on_refresh(
        gcs: GcsServer, campaign_dir: Path, tmp_path: Path) -> None:
    # The directory as the runner leaves it mid-campaign: the manifest and two of the four
    # parts (each part appears complete, by rename, as the runner writes it).
    running = tmp_path / "running"
    shutil.copytree(campaign_dir, running)
    parts = sorted((running / "flights").glob("flight-*.parquet"))
    held = tmp_path / "held"
    held.mkdir()
    for p in parts[2:]:
        p.rename(held / p.name)
    with gcs.client() as c:
        first = _register(c, running)
        assert (first["flights_done"], first["flights_planned"]) == (2, FLIGHTS)
        assert first["status_counts"] == {"ok": 2}
        (held / parts[2].name).rename(parts[2])  # the runner finishes a third flight
        listed = c.get("/api/campaigns").json()
        assert [(x["flights_done"], x["status_counts"]) for x in listed] == [(3, {"ok": 3})]
        (held / parts[3].name).rename(parts[3])
        assert c.post(f"/api/campaigns/{first['id']}/refresh").status_code == 401
        refreshed = c.post(f"/api/campaigns/{first['id']}/refresh", headers=AUTH)
        assert refreshed.status_code == 200, refreshed.text
        detail = c.get(f"/api/campaigns/{first['id']}").json()
        missing = c.post("/api/campaigns/0123abcd/refresh", headers=AUTH)
        shutil.rmtree(running)
        gone = c.post(f"/api/campaigns/{first['id']}/refresh", headers=AUTH)
        still = c.get(f"/api/campaigns/{first['id']}")
    assert refreshed.json()["flights_done"] == FLIGHTS
    assert refreshed.json()["registered_at"] == first["registered_at"]  # the list's order
    assert [f["index"] for f in detail["flights"]] == list(range(FLIGHTS))
    assert missing.status_code == 404
    assert gone.status_code == 422 and "no such directory" in gone.json()["detail"]
    assert still.status_code == 200 and still.json()["flights_done"] == FLIGHTS


def _dominated(p: tuple[float, float], others: list[tuple[float, float]]) -> bool:
    return any(q[0] <= p[0] and q[1] <= p[1] and q != p for q in others)


def test_campaign_analysis_matches_numpy_scipy_and_a_brute_force_pareto_front(
        gcs: GcsServer, campaign_dir: Path) -> None:
    rows = _rows(campaign_dir)
    with gcs.client() as c:
        summary = _register(c, campaign_dir)
        reply = c.get(f"/api/campaigns/{summary['id']}/analysis")
        missing = c.get("/api/campaigns/0123abcd/analysis")
    assert reply.status_code == 200, reply.text
    analysis = reply.json()
    assert missing.status_code == 404
    assert (analysis["flights_done"], analysis["flights_planned"]) == (FLIGHTS, FLIGHTS)
    hists = {h["metric"]: h for h in analysis["histograms"]}
    assert set(hists) == set(summary["metrics"])
    values = np.array([r[TRACKING] for r in rows])
    counts, edges = np.histogram(values, bins=np.histogram_bin_edges(values, bins="auto"))
    assert hists[TRACKING]["counts"] == counts.tolist()
    assert hists[TRACKING]["edges"] == pytest.approx(edges.tolist())
    assert (hists[TRACKING]["n"], hists[TRACKING]["missing"]) == (FLIGHTS, 0)
    cells = {(s["input"], s["metric"]): s for s in analysis["sensitivity"]}
    assert len(cells) == len(summary["inputs"]) * len(summary["metrics"])
    for inp in ("mass", "VX_KR"):
        expected = spearmanr([r[inp] for r in rows], [r[TRACKING] for r in rows])
        cell = cells[(inp, TRACKING)]
        assert cell["n"] == FLIGHTS and cell["note"] is None
        assert cell["rho"] == pytest.approx(float(expected.statistic))
        assert cell["p_value"] == pytest.approx(float(expected.pvalue))
    constant = cells[("wind_e_m_s", TRACKING)]
    assert constant["rho"] is None and constant["note"] == "the input is constant"
    pareto = analysis["pareto"]
    assert (pareto["x"], pareto["y"]) == (TRACKING, ENERGY)
    assert (pareto["x_sense"], pareto["y_sense"]) == ("min", "min")
    pts = {r["index"]: (r[TRACKING], r[ENERGY]) for r in rows if r["status"] == "ok"}
    front = {i for i, p in pts.items() if not _dominated(p, list(pts.values()))}
    assert set(pareto["front"]) == front and front
    assert {p["index"] for p in pareto["points"]} == set(pts)
    assert all(p["front"] == (p["index"] in front) for p in pareto["points"])


def test_campaign_fly_refuses_without_a_vehicle_unknown_flights_and_missing_files(
        gcs: GcsServer, campaign_dir: Path, tmp_path: Path) -> None:
    moved = tmp_path / "moved"
    shutil.copytree(campaign_dir, moved)
    manifest = json.loads((moved / "campaign.json").read_text())
    manifest["source"] = str(tmp_path / "elsewhere" / "spec.yaml")  # spec and csv not here
    (moved / "campaign.json").write_text(json.dumps(manifest))
    with gcs.client() as c:
        cid = _register(c, campaign_dir)["id"]
        unauthorized = c.post(f"/api/campaigns/{cid}/flights/0/fly")
        no_vehicle = c.post(f"/api/campaigns/{cid}/flights/0/fly", headers=AUTH)
        no_campaign = c.post("/api/campaigns/0123abcd/flights/0/fly", headers=AUTH)
        no_flight = c.post(f"/api/campaigns/{cid}/flights/{FLIGHTS}/fly", headers=AUTH)
        _register(c, moved)  # the same campaign (spec hash), now without its trajectory file
        no_file = c.post(f"/api/campaigns/{cid}/flights/0/fly", headers=AUTH)
        trajectories = c.get("/api/trajectories").json()
    assert unauthorized.status_code == 401
    assert no_vehicle.status_code == 409, no_vehicle.text
    assert "no vehicle" in no_vehicle.json()["detail"]
    assert no_campaign.status_code == 404 and "0123abcd" in no_campaign.json()["detail"]
    assert no_flight.status_code == 404 and f"no flight {FLIGHTS}" in no_flight.json()["detail"]
    assert no_file.status_code == 422 and "short.csv" in no_file.json()["detail"]
    assert not [t for t in trajectories if not t["builtin"]]  # nothing half-stored


def test_campaign_fly_refuses_an_armed_vehicle_and_a_px4_without_sim_parameters(
        campaign_dir: Path, tmp_path: Path) -> None:
    port = free_udp_port()
    server = _server(tmp_path, port)
    peer = FakeVehicle(port).start()  # PX4's parameters, none of the simulator's SIM_
    try:
        server.wait_vehicle(peer)
        with server.client() as c:
            cid = _register(c, campaign_dir)["id"]
            not_sim = c.post(f"/api/campaigns/{cid}/flights/0/fly", headers=AUTH)
            peer.armed = True
            wait_for(lambda: c.get("/api/state").json()["armed"], 30, "the armed state")
            armed = c.post(f"/api/campaigns/{cid}/flights/0/fly", headers=AUTH)
            sets = [m for m in peer.received if m.get_type() == "PARAM_SET"]
    finally:
        peer.stop()
        server.stop()
    assert not_sim.status_code == 409, not_sim.text
    assert not_sim.json()["detail"] == "not a VoliroX simulator: it has no SIM_MASS_ERR"
    assert armed.status_code == 409 and "armed" in armed.json()["detail"]
    assert sets == []  # nothing was changed on the vehicle
