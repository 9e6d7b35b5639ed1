"""REST/WebSocket API (docs/api.md) under real uvicorn, against a PX4-like UDP test peer.

One ground station per module (fast); the peer (conftest.FakeVehicle) talks real MAVLink to it.
Auth and bad-input tests for every mutating endpoint are in test_api_fuzz.py.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
import websockets.sync.client as ws_client
from _support.waiting import wait_for
from test_api_support import AUTH, GcsServer, free_udp_port, make_settings
from websockets.exceptions import ConnectionClosed

CLIMB_CSV = b"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n4.0,0,0,2.0,1,0,0,0\n"


@pytest.fixture(scope="module")
def gcs_port() -> int:
    """Overrides conftest's per-test port: the module's ground station listens here."""
    return free_udp_port()


@pytest.fixture(scope="module")
def gcs(gcs_port: int, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    data_dir = tmp_path_factory.mktemp("gcs-data")
    frontend = tmp_path_factory.mktemp("frontend")
    (frontend / "index.html").write_text("<!doctype html><title>VoliroX</title>")
    (frontend / "assets").mkdir()
    (frontend / "assets" / "app.js").write_text("console.log('x')")
    server = GcsServer(
        make_settings(data_dir, gcs_port, frontend_dir=frontend, viser_enabled=True)
    ).start()
    yield server
    server.stop()


@pytest.fixture
def vehicle(vehicle_factory: Callable[..., Any], gcs: GcsServer) -> Any:
    peer = vehicle_factory()
    gcs.wait_vehicle(peer)
    return peer


# ---------------------------------------------------------------------- health, docs, frontend
def test_api_health_reports_version_link_and_viser_url(
    client: httpx.Client, gcs: GcsServer
) -> None:
    body = client.get("/api/health").json()
    assert body["status"] == "ok"
    assert body["version"]
    assert body["link"]["url"] == gcs.settings.link
    assert body["link"]["state"] in ("waiting", "connected", "lost")
    assert body["viser_url"] == f"http://127.0.0.1:{gcs.settings.viser_port}/"
    # the viser server really is there, serving its web client
    page = httpx.get(body["viser_url"], timeout=5.0)
    assert page.status_code == 200
    assert "<html" in page.text.lower()


def test_api_openapi_lists_every_documented_path(client: httpx.Client) -> None:
    paths = client.get("/api/openapi.json").json()["paths"]
    for path in (
        "/api/health",
        "/api/auth/check",
        "/api/state",
        "/api/commands/{name}",
        "/api/params",
        "/api/params/{name}",
        "/api/trajectories",
        "/api/trajectories/{traj_id}",
        "/api/trajectories/{traj_id}/preview",
        "/api/trajectories/{traj_id}/execute",
        "/api/executor",
        "/api/executor/abort",
        "/api/recording/start",
        "/api/recording/stop",
        "/api/flights",
        "/api/flights/{flight_id}",
        "/api/flights/{flight_id}/mcap",
        "/api/flights/{flight_id}/report",
        "/api/vehicle/logs",
        "/api/vehicle/logs/{log_id}/download",
        "/api/vehicle/logs/{log_id}/file",
        "/api/analysis/maps",
    ):
        assert path in paths, path


def test_api_frontend_served_with_spa_fallback(client: httpx.Client) -> None:
    index = client.get("/")
    assert index.status_code == 200
    assert "VoliroX" in index.text
    assert client.get("/assets/app.js").text == "console.log('x')"
    deep = client.get("/flights/abc")  # client-side route -> index.html
    assert deep.status_code == 200
    assert "VoliroX" in deep.text
    missing_api = client.get("/api/no-such-thing")
    assert missing_api.status_code == 404
    assert "no API endpoint" in missing_api.json()["detail"]
    escape = client.get("/..%2f..%2fetc%2fpasswd")
    assert "root:" not in escape.text


def test_api_auth_check_tells_valid_from_invalid(client: httpx.Client) -> None:
    assert client.get("/api/auth/check", headers=AUTH).json() == {"valid": True}
    bad = {"Authorization": "Bearer nope"}
    assert client.get("/api/auth/check", headers=bad).json() == {"valid": False}
    assert client.get("/api/auth/check").json() == {"valid": False}


# ---------------------------------------------------------------------- state and telemetry
def test_api_state_shows_vehicle_pose_in_enu(client: httpx.Client, vehicle: Any) -> None:
    wait_for(lambda: client.get("/api/state").json()["position_m"] is not None, 5.0, "a position")
    state = client.get("/api/state").json()
    assert state["link"]["state"] == "connected"
    assert state["link"]["autopilot"] == "PX4"
    # the peer reports NED (1, 2, -1.5): ENU (2, 1, 1.5)
    assert state["position_m"] == pytest.approx([2.0, 1.0, 1.5], abs=1e-4)
    assert len(state["rotors"]) == 12
    assert len(state["arms"]) == 6
    assert state["executor"]["state"] == "idle"


def test_api_ws_telemetry_streams_vehicle_state_frames(gcs: GcsServer, vehicle: Any) -> None:
    url = gcs.url.replace("http://", "ws://") + "/api/ws/telemetry?rate_hz=50"
    with ws_client.connect(url, open_timeout=5) as ws:
        frames = [json.loads(ws.recv(timeout=5)) for _ in range(10)]
        # until the vehicle's time moves on (a starved peer may skip a few of its periods)
        deadline = time.monotonic() + 5.0
        while frames[-1]["time_s"] <= frames[0]["time_s"] and time.monotonic() < deadline:
            frames.append(json.loads(ws.recv(timeout=5)))
    times = [f["time_s"] for f in frames]
    assert all(f["link"]["state"] == "connected" for f in frames)
    assert times == sorted(times)
    assert times[-1] > times[0], "frames did not carry fresh vehicle data"
    assert {"position_m", "rotors", "arms", "executor", "not_reported"} <= frames[0].keys()


@pytest.mark.parametrize("rate_hz", [5.0, 20.0])
def test_api_ws_telemetry_frames_come_at_the_requested_rate(
    gcs: GcsServer, vehicle: Any, rate_hz: float
) -> None:
    """The client's rate is the one its frames are scheduled at (the pacing itself is
    FrameSchedule's, unit-tested with a synthetic clock in test_fanout.py), and never more
    frames than one per period: the peer sends at 50 Hz, faster than either rate. How close
    to the rate a loaded machine comes is benchmarks/bench_load.py's measure."""
    url = gcs.url.replace("http://", "ws://") + f"/api/ws/telemetry?rate_hz={rate_hz:g}"
    window_s = 2.0
    with ws_client.connect(url, open_timeout=5) as ws:
        ws.recv(timeout=30)
        assert [s.rate_hz for s in gcs.services.telemetry.client_slots()] == [rate_hz]
        t0 = time.monotonic()
        n = 0
        while time.monotonic() - t0 < window_s:
            ws.recv(timeout=30)
            n += 1
    # at most one frame per slot, plus the slot in progress at each end of the window
    assert 1 <= n <= rate_hz * window_s + 2, n


@pytest.mark.parametrize("rate", ["0", "500", "fast"])
def test_api_ws_telemetry_bad_rate_closes_with_reason(gcs: GcsServer, rate: str) -> None:
    url = gcs.url.replace("http://", "ws://") + f"/api/ws/telemetry?rate_hz={rate}"
    with ws_client.connect(url, open_timeout=5) as ws, pytest.raises(ConnectionClosed) as info:
        ws.recv(timeout=5)
    assert info.value.rcvd is not None
    assert info.value.rcvd.code == 1008
    assert "rate_hz" in info.value.rcvd.reason


# ---------------------------------------------------------------------- commands
def test_api_arm_accepted_by_vehicle(client: httpx.Client, vehicle: Any) -> None:
    r = client.post("/api/commands/arm", headers=AUTH)
    assert r.status_code == 200, r.text
    assert r.json()["accepted"] is True
    assert r.json()["result"] == "ACCEPTED"
    wait_for(lambda: client.get("/api/state").json()["armed"], 5.0, "armed state")
    r = client.post("/api/commands/disarm", headers=AUTH)
    assert r.status_code == 200


def test_api_arm_refused_409_with_vehicle_reason(client: httpx.Client, vehicle: Any) -> None:
    vehicle.refuse_arm_reason = "Arming denied: battery low"
    r = client.post("/api/commands/arm", headers=AUTH)
    assert r.status_code == 409
    assert "battery low" in r.json()["detail"]


def test_api_hold_switches_px4_mode(client: httpx.Client, vehicle: Any) -> None:
    vehicle.custom_mode = 6 << 16  # OFFBOARD
    wait_for(lambda: client.get("/api/state").json()["mode"] == "OFFBOARD", 5.0, "OFFBOARD")
    r = client.post("/api/commands/hold", headers=AUTH)
    assert r.status_code == 200
    wait_for(lambda: client.get("/api/state").json()["mode"] == "HOLD", 5.0, "HOLD")


def test_api_takeoff_altitude_sent(client: httpx.Client, vehicle: Any) -> None:
    # H9 (issue 4 defect 4): this peer never reports HOME_POSITION, so a take-off altitude
    # (AMSL for PX4) cannot be computed: 409 naming it, nothing sent (it used to send the
    # relative 2.0 m as AMSL). The AMSL value itself: test_link.py takeoff tests.
    r = client.post("/api/commands/takeoff", headers=AUTH, json={"altitude_m": 2.0})
    assert r.status_code == 409, r.text
    assert "home position" in r.json()["detail"]
    r = client.post("/api/commands/takeoff", headers=AUTH)  # the vehicle's own altitude
    assert r.status_code == 200, r.text
    takeoffs = [m for m in vehicle.received if m.get_type() == "COMMAND_LONG" and m.command == 22]
    assert takeoffs, "MAV_CMD_NAV_TAKEOFF never reached the vehicle"
    assert math.isnan(takeoffs[-1].param7)


def test_api_command_without_vehicle_409(client: httpx.Client, gcs: GcsServer) -> None:
    if gcs.services.link.link_state == "connected":  # an earlier test's vehicle, now stopped
        gcs.wait_link("lost")
    r = client.post("/api/commands/arm", headers=AUTH)
    assert r.status_code == 409
    assert "link" in r.json()["detail"]


# ---------------------------------------------------------------------- parameters
def test_api_params_list_get_set(client: httpx.Client, vehicle: Any) -> None:
    params = client.get("/api/params").json()
    names = {p["name"]: p for p in params}
    assert names["MPC_XY_VEL_MAX"] == {"name": "MPC_XY_VEL_MAX", "value": 12.0, "type": "float"}
    assert names["VX_TRAJ"]["type"] == "int32"
    assert client.get("/api/params/VX_TRAJ").json()["value"] == 2
    r = client.put("/api/params/MPC_XY_VEL_MAX", headers=AUTH, json={"value": 8.5})
    assert r.status_code == 200, r.text
    assert r.json()["value"] == pytest.approx(8.5)


def test_api_param_unknown_404_and_refused_422(client: httpx.Client, vehicle: Any) -> None:
    r = client.get("/api/params/NO_SUCH_PARAM")
    assert r.status_code == 404
    assert "NO_SUCH_PARAM" in r.json()["detail"]
    r = client.put("/api/params/MPC_XY_VEL_MAX", headers=AUTH, json={"value": 50.0})
    assert r.status_code == 422
    assert "out of range" in r.json()["detail"]
    r = client.put("/api/params/VX_TRAJ", headers=AUTH, json={"value": 1.5})
    assert r.status_code == 422
    assert "int32" in r.json()["detail"]


# ---------------------------------------------------------------------- trajectories
def test_api_trajectory_upload_list_preview_delete(client: httpx.Client) -> None:
    r = client.post(
        "/api/trajectories", headers=AUTH, files={"file": ("climb.csv", CLIMB_CSV, "text/csv")}
    )
    assert r.status_code == 201, r.text
    summary = r.json()
    assert summary["builtin"] is False
    assert summary["duration_s"] == pytest.approx(4.0)
    assert summary["keyframes"] == 2
    assert summary["position_max_m"][2] == pytest.approx(2.0, abs=1e-6)
    listed = client.get("/api/trajectories").json()
    ids = [t["id"] for t in listed]
    assert summary["id"] in ids
    assert "paper-flip" in ids and "hover" in ids
    assert all(t["builtin"] for t in listed if t["id"] == "hover")

    prev = client.get(f"/api/trajectories/{summary['id']}/preview", params={"n": 50}).json()
    assert len(prev["t_s"]) == 50
    assert prev["position_m"][0] == pytest.approx([0.0, 0.0, 1.5], abs=1e-9)
    assert prev["position_m"][-1] == pytest.approx([0.0, 0.0, 2.0], abs=1e-9)
    assert len(prev["euler_deg"][0]) == 3 and len(prev["quat_wxyz"][0]) == 4
    assert max(prev["speed_m_s"]) > 0.1

    assert client.delete(f"/api/trajectories/{summary['id']}", headers=AUTH).status_code == 204
    assert client.get(f"/api/trajectories/{summary['id']}").status_code == 404


def test_api_trajectory_show_draws_planned_path_in_3d_view(
    client: httpx.Client, gcs: GcsServer
) -> None:
    plan = gcs.services.scene._h["plan"]
    plan.visible = False
    assert client.post("/api/trajectories/paper-flip/show").status_code == 401
    assert plan.visible is False
    r = client.post("/api/trajectories/paper-flip/show", headers=AUTH)
    assert r.status_code == 204, r.text
    assert plan.visible is True
    # one segment per pair of the planned samples, starting at the trajectory's first pose
    assert plan.points.shape[1:] == (2, 3)
    assert plan.points[0, 0] == pytest.approx([0.0, 0.0, 1.5], abs=1e-6)
    assert client.post("/api/trajectories/nope/show", headers=AUTH).status_code == 404


def test_api_trajectory_persists_across_restart(gcs_port: int, tmp_path: Path) -> None:
    first = GcsServer(make_settings(tmp_path, free_udp_port())).start()
    try:
        with first.client() as c:
            files = {"file": ("climb.csv", CLIMB_CSV, "text/csv")}
            traj_id = c.post("/api/trajectories", headers=AUTH, files=files).json()["id"]
    finally:
        first.stop()
    second = GcsServer(make_settings(tmp_path, free_udp_port())).start()
    try:
        with second.client() as c:
            assert c.get(f"/api/trajectories/{traj_id}").json()["name"] == "climb"
    finally:
        second.stop()


def test_api_trajectory_invalid_quaternion_422_with_issue(client: httpx.Client) -> None:
    bad = b"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n2,0,0,1.5,1.3,0,0,0\n"
    r = client.post("/api/trajectories", headers=AUTH, files={"file": ("bad.csv", bad)})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail["message"]
    issue = detail["issues"][0]
    assert issue["index"] == 1
    assert issue["field"].startswith("q")
    assert "norm" in issue["message"] or "unit" in issue["message"]


def test_api_trajectory_wrong_suffix_422_names_it(client: httpx.Client) -> None:
    r = client.post("/api/trajectories", headers=AUTH, files={"file": ("t.txt", CLIMB_CSV)})
    assert r.status_code == 422
    assert ".txt" in r.json()["detail"]


def test_api_trajectory_over_upload_limit_413(client: httpx.Client, gcs: GcsServer) -> None:
    big = b"t,x,y,z,qw,qx,qy,qz\n" + b"0,0,0,1.5,1,0,0,0\n" * (
        gcs.settings.max_upload_bytes // 18 + 10
    )
    r = client.post("/api/trajectories", headers=AUTH, files={"file": ("big.csv", big)})
    assert r.status_code == 413
    assert "limit" in r.json()["detail"]


def test_api_builtin_trajectory_cannot_be_deleted(client: httpx.Client) -> None:
    r = client.delete("/api/trajectories/hover", headers=AUTH)
    assert r.status_code == 409
    assert "built-in" in r.json()["detail"]


def test_api_execute_on_ground_409(client: httpx.Client, vehicle: Any) -> None:
    vehicle.armed = False
    r = client.post("/api/trajectories/hover/execute", headers=AUTH)
    assert r.status_code == 409
    assert "armed" in r.json()["detail"] or "airborne" in r.json()["detail"]
    assert client.get("/api/executor").json()["state"] == "idle"


def test_api_executor_abort_when_idle_returns_status(client: httpx.Client) -> None:
    r = client.post("/api/executor/abort", headers=AUTH)
    assert r.status_code == 200
    assert r.json()["state"] in ("idle", "aborted")


# ---------------------------------------------------------------------- onboard logs
def test_api_vehicle_log_download_with_progress(client: httpx.Client, vehicle: Any) -> None:
    logs = client.get("/api/vehicle/logs").json()
    assert logs == [{"id": 0, "time_utc": "2023-11-14T22:13:20+00:00", "size_bytes": 1000}]
    r = client.post("/api/vehicle/logs/0/download", headers=AUTH)
    assert r.status_code == 200
    assert r.json()["size_bytes"] == 1000
    wait_for(
        lambda: client.get("/api/vehicle/logs/0/download").json()["state"] == "done",
        5.0,
        "the log download done",
    )
    status = client.get("/api/vehicle/logs/0/download").json()
    assert status["received_bytes"] == 1000
    body = client.get("/api/vehicle/logs/0/file").content
    assert body == vehicle.log_data[0]


def test_api_vehicle_log_download_reports_progress_while_it_runs(
    client: httpx.Client, vehicle_factory: Callable[..., Any], gcs: GcsServer
) -> None:
    size = 90 * 120  # 120 LOG_DATA chunks, paced at 5 ms: about 0.6 s of transfer
    peer = vehicle_factory(log_sizes=(size,), log_chunk_period_s=0.005)
    gcs.wait_vehicle(peer)
    assert client.post("/api/vehicle/logs/0/download", headers=AUTH).status_code == 200
    seen: list[int] = []
    deadline = time.monotonic() + 20.0
    while time.monotonic() < deadline:
        status = client.get("/api/vehicle/logs/0/download").json()
        seen.append(status["received_bytes"])
        if status["state"] != "running":
            break
        time.sleep(0.02)
    assert status["state"] == "done" and seen[-1] == size
    assert any(0 < n < size for n in seen), seen  # progress, not only the end
    assert seen == sorted(seen)
    assert client.get("/api/vehicle/logs/0/file").content == peer.log_data[0]


def test_api_vehicle_log_unknown_404(client: httpx.Client, vehicle: Any) -> None:
    assert client.post("/api/vehicle/logs/7/download", headers=AUTH).status_code == 404
    assert client.get("/api/vehicle/logs/7/file").status_code == 404


# ---------------------------------------------------------------------- flights
def test_api_unknown_flight_404(client: httpx.Client) -> None:
    for path in ("/api/flights/nope", "/api/flights/nope/mcap", "/api/flights/nope/report"):
        r = client.get(path)
        assert r.status_code == 404, path
        assert "nope" in r.json()["detail"]


# ---------------------------------------------------------------------- analysis maps
def test_api_analysis_maps_shapes_and_cache(client: httpx.Client, gcs: GcsServer) -> None:
    r = client.get("/api/analysis/maps", params={"n": 60})
    assert r.status_code == 200, r.text
    maps = r.json()
    assert len(maps["directions"]) == 60
    for key in (
        "force_envelope_n",
        "force_envelope_physical_n",
        "cond_plain",
        "cond_handled",
        "hover_power_w",
        "eta_p",
        "eta_f",
    ):
        assert len(maps[key]) == 60, key
    norms = [sum(c * c for c in d) ** 0.5 for d in maps["directions"]]
    assert all(abs(n - 1.0) < 1e-9 for n in norms)
    # the physical envelope bounds the allocator's; hover power is at least the best case
    pairs = zip(maps["force_envelope_physical_n"], maps["force_envelope_n"], strict=True)
    assert all(p >= a - 1e-6 for p, a in pairs)
    hover_w = gcs.services.model.hover_power_w
    assert min(maps["hover_power_w"]) >= hover_w * (1 - 1e-6)
    assert 60 in gcs.services.maps_cache
    assert client.get("/api/analysis/maps", params={"n": 60}).json() == maps
