"""The Campaigns page's "fly this configuration" end to end: a real campaign of the real
simulator, registered in a real ground station (uvicorn) connected to a real `voliro-sim run`;
``POST /api/campaigns/{id}/flights/{index}/fly`` sets the simulator's SIM_ world parameters and
the flight's VX_ parameters, and the simulator reports the flight's values back over MAVLink to
a second client (pymavlink on its API link, not the ground station's code)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import duckdb
import numpy as np
import pytest
from _support.campaigns import run_campaign
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for
from pymavlink import mavutil
from voliro_core.mavlink.params import decode_param_value
from voliro_core.sim_inputs import SIM_EFFECT_PARAMS, SIM_INPUT_PARAMS, SIM_SEED_PARAM

pytestmark = pytest.mark.slow  # a campaign and a real-time simulator start
FLY_INDEX = 3


@pytest.fixture(scope="module")
def campaign_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("campaign")
    return run_campaign(
        folder,
        "name: fly-test\ntrajectories: [short.csv]\nsamples: 2\n"
        "flights:\n  model_errors:\n    mass: {uniform: [-0.05, 0.05]}\n"
        "    com_x_m: {uniform: [-0.01, 0.01]}\n"
        "  disturbances:\n    wind_e_m_s: 0.5\n    gust_std_m_s: {uniform: [0.0, 0.5]}\n"
        "  sensors:\n    mocap_position_noise_m: 0.002\n"
        "  effects:\n    coaxial_interference: true\n"
        "  params:\n    VX_KR: {grid: [150, 250]}\n")


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[tuple[GcsServer, Any]]:
    gcs_port, api_port = free_udp_port(), free_udp_port()
    reader = mavutil.mavlink_connection(f"udpin:127.0.0.1:{api_port}", dialect="common",
                                        source_system=246)
    with SimRun(gcs_port, api_port) as sim:
        server = GcsServer(make_settings(tmp_path / "gcs", gcs_port)).start()
        try:
            link = server.services.link
            wait_for(lambda: link.link_state == "connected", 120.0, "the simulator's link",
                     check=sim.check_running)
            assert reader.wait_heartbeat(timeout=120) is not None
            yield server, reader
        finally:
            server.stop()
            reader.close()


def _read(conn: Any, name: str) -> float | int:
    for _ in range(5):
        conn.mav.param_request_read_send(1, 1, name.encode(), -1)
        m = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=5,
                            condition=f"PARAM_VALUE.param_id == '{name}'")
        if m is not None:
            value: float | int = decode_param_value(m.param_value, m.param_type)
            return value
    raise AssertionError(f"the simulator did not report {name}")


def test_campaign_fly_sets_the_simulator_to_the_flights_world_and_stores_its_trajectory(
        stack: tuple[GcsServer, Any], campaign_dir: Path) -> None:
    server, reader = stack
    rel = duckdb.sql(f"SELECT * FROM read_parquet('{campaign_dir}/flights/*.parquet') "
                     f"WHERE index = {FLY_INDEX}")
    row = dict(zip(rel.columns, rel.fetchall()[0], strict=True))
    with server.client() as c:
        cid = c.post("/api/campaigns", json={"path": str(campaign_dir)}, headers=AUTH).json()["id"]
        reply = c.post(f"/api/campaigns/{cid}/flights/{FLY_INDEX}/fly", headers=AUTH)
        assert reply.status_code == 200, reply.text
        result = reply.json()
        trajectory = c.get(f"/api/trajectories/{result['trajectory_id']}")
    expected: dict[str, float | int] = {
        SIM_INPUT_PARAMS[k]: row[k] for k in ("mass", "com_x_m", "wind_e_m_s", "gust_std_m_s",
                                               "mocap_position_noise_m")}
    expected["VX_KR"] = row["VX_KR"]
    expected[SIM_EFFECT_PARAMS["coaxial_interference"]] = 1
    expected[SIM_EFFECT_PARAMS["airflow_interference"]] = 0
    expected[SIM_SEED_PARAM] = row["seed"]
    set_by = {p["name"]: p for p in result["params"]}
    for name, value in expected.items():
        assert set_by[name]["value"] == pytest.approx(np.float32(value)), name
        reported = _read(reader, name)  # the simulator's own answer, to another client
        assert reported == pytest.approx(np.float32(value), rel=1e-6), name
    # the world inputs this campaign does not vary are back at the simulator's defaults
    for column in ("wind_n_m_s", "inertia_scale"):
        assert set_by[SIM_INPUT_PARAMS[column]]["source"] == "default", column
    assert result["not_reset"] == []
    assert trajectory.status_code == 200
    assert trajectory.json()["builtin"] is False
    assert trajectory.json()["duration_s"] == pytest.approx(1.0)
