"""The parameter editor's API against the real simulator (`voliro-sim run`) over loopback UDP:
PX4 component metadata over MAVLink FTP, a refusal in the vehicle's own words, and a
QGroundControl .params file downloaded, edited and diffed."""

from __future__ import annotations

import json
import lzma
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for
from voliro_core.mavlink import qgc_params

pytestmark = pytest.mark.slow
pytest.importorskip("voliro_sim", reason="voliro_sim is not installed (ground station only)")


@pytest.fixture(scope="module")
def fs_root(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("sim-fs")


@pytest.fixture(scope="module")
def gcs(fs_root: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    gcs_port = free_udp_port()
    with SimRun(gcs_port, free_udp_port(), extra=("--fs-root", str(fs_root))) as sim:
        server = GcsServer(make_settings(tmp_path_factory.mktemp("gcs"), gcs_port)).start()
        try:
            link = server.services.link
            wait_for(lambda: link.link_state == "connected", 120.0, "the simulator's link",
                     check=sim.check_running)  # fmt: skip
            yield server
        finally:
            server.stop()


@pytest.fixture
def client(gcs: GcsServer) -> Iterator[httpx.Client]:
    with gcs.client() as c:
        yield c


def test_params_metadata_comes_from_the_vehicle_over_ftp_as_the_sim_wrote_it(
    client: httpx.Client, gcs: GcsServer, fs_root: Path
) -> None:
    ftp_messages: list[int] = []
    link = gcs.services.link

    def count(msg: object, *_: object) -> None:
        if getattr(msg, "get_type", lambda: "")() == "FILE_TRANSFER_PROTOCOL":
            ftp_messages.append(1)

    link.add_listener(count)
    try:
        r = client.get("/api/params/metadata")
        assert r.status_code == 200, r.text
        body = r.json()
        assert body["source"] == "vehicle", body.get("fallback_reason")
        assert body["uri"] == "mftp://etc/extras/parameters.json.xz"
        # The same document as the file the simulator serves, read here with xz directly.
        on_disk = json.loads(
            lzma.decompress((fs_root / "etc/extras/parameters.json.xz").read_bytes())
        )
        assert [p["name"] for p in body["parameters"]] == [p["name"] for p in on_disk["parameters"]]
        kp = next(p for p in body["parameters"] if p["name"] == "VX_KP")
        disk_kp = next(p for p in on_disk["parameters"] if p["name"] == "VX_KP")
        for field in ("type", "shortDesc", "units", "min", "max", "default", "group"):
            assert kp[field] == disk_kp[field], field
        assert any(p["bitmask"] for p in body["parameters"])
        assert any(p["values"] for p in body["parameters"])
        downloaded = len(ftp_messages)
        assert downloaded > 0
        # Unchanged URI and CRC: served from the cache, no second download.
        assert client.get("/api/params/metadata").json()["source"] == "vehicle"
        assert len(ftp_messages) == downloaded
    finally:
        link.remove_listener(count)


def test_params_refusal_is_the_vehicles_text_once_and_whole(client: httpx.Client) -> None:
    r = client.put("/api/params/VX_KP", headers=AUTH, json={"value": -5})
    assert r.status_code == 422
    # The simulator's STATUSTEXT (56 characters: two chunks), joined without a separator.
    assert r.json()["detail"] == "param VX_KP refused: VX_KP = -5 is out of range [0, 1000]"


def test_params_file_download_edit_and_diff_names_each_change(client: httpx.Client) -> None:
    r = client.get("/api/params/file")
    assert r.status_code == 200, r.text
    assert "attachment" in r.headers["content-disposition"]
    text = r.text
    assert text.startswith("# Onboard parameters for Vehicle 1\n")
    assert "\n# Vehicle-Id Component-Id Name Value Type\n" in text
    rows = {p.name: p for p in qgc_params.parse(text)}
    assert rows["VX_TRAJ"].param_type == qgc_params.MAV_PARAM_TYPE_INT32
    assert rows["VX_KP"].param_type == qgc_params.MAV_PARAM_TYPE_REAL32
    # Our own file, unedited, changes nothing.
    same = _diff(client, text)
    assert same["changes"] == [] and same["unknown"] == [] and same["unchanged"] == len(rows)
    edited = text.replace(
        f"\tVX_KP\t{qgc_params.format_value(rows['VX_KP'].value, 9)}\t", "\tVX_KP\t60\t"
    ).replace(f"\tVX_TRAJ\t{rows['VX_TRAJ'].value}\t", "\tVX_TRAJ\t3\t")
    edited += "1\t1\tNO_SUCH_PARAM\t1\t6\n"
    diff = _diff(client, edited)
    by_name = {c["name"]: c for c in diff["changes"]}
    assert set(by_name) == {"VX_KP", "VX_TRAJ"}
    assert by_name["VX_KP"]["file_value"] == 60.0
    assert by_name["VX_KP"]["current"] == pytest.approx(rows["VX_KP"].value)
    assert by_name["VX_TRAJ"] == {
        "line": rows["VX_TRAJ"].line, "name": "VX_TRAJ", "type": "int32",
        "current": rows["VX_TRAJ"].value, "file_value": 3,
    }  # fmt: skip
    assert diff["unknown"] == ["NO_SUCH_PARAM"]
    bad = client.post(
        "/api/params/file/diff", files={"file": ("v.params", text + "1\t1\tVX_KP 2\n")}
    )
    assert bad.status_code == 422
    assert bad.json()["detail"].startswith(f"line {len(text.splitlines()) + 1}: 3 tab-separated")


def _diff(client: httpx.Client, text: str) -> dict[str, Any]:
    r = client.post("/api/params/file/diff", files={"file": ("vehicle.params", text)})
    assert r.status_code == 200, r.text
    body: dict[str, Any] = r.json()
    return body
