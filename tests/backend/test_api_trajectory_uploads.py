"""Hostile trajectory uploads and the trajectory files on disk, through a real uvicorn.

Alias bombs, numbers no float64 holds, 20,000 CSV columns and 150,000 unknown keys each get
a small 422 naming the problem while the rest of the API keeps answering; an uploaded JSON
trajectory survives a restart (source and summary in separate files); an old-layout data
directory is migrated, its broken files reported and left alone; a failed write leaves no file.
"""

from __future__ import annotations

import errno
import json
import os
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.hostile_files import HUGE_INT, alias_bomb, many_keys_json, wide_csv
from _support.waiting import wait_for
from test_api_support import AUTH, GcsServer, free_udp_port, make_settings
from voliro_core.model import VehicleModel
from voliro_core.trajectory import parse_trajectory
from voliro_gcs.trajectories import TrajectoryStore
from voliro_gcs.trajectories.store import summarise

JSON_OK = json.dumps(
    {
        "name": "climb-json",
        "keyframes": [
            {"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]},
            {"t": 4, "position": [0, 0, 2.0], "quat_wxyz": [1, 0, 0, 0]},
        ],
    },
    indent=1,
).encode()
CSV_OK = b"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n4.0,0,0,2.0,1,0,0,0\n"
BODY_LIMIT_BYTES = 16 * 1024  # what a 422 may weigh, whatever was uploaded


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path_factory.mktemp("gcs-data"), free_udp_port()))
    server.start()
    yield server
    server.stop()


def upload(client: httpx.Client, name: str, data: bytes) -> httpx.Response:
    return client.post("/api/trajectories", headers=AUTH, files={"file": (name, data)})


def stored_files(gcs: GcsServer) -> list[str]:
    return sorted(p.name for p in Path(gcs.settings.trajectories_dir).iterdir())


def issues_of(r: httpx.Response) -> list[dict[str, Any]]:
    assert r.status_code == 422, r.text
    assert len(r.content) < BODY_LIMIT_BYTES, len(r.content)
    issues: list[dict[str, Any]] = r.json()["detail"]["issues"]
    return issues


# ---------------------------------------------------------------------- hostile uploads
def test_upload_yaml_alias_bomb_422_while_health_keeps_answering(
    client: httpx.Client, gcs: GcsServer
) -> None:
    bomb = alias_bomb().encode()
    assert len(bomb) < 1500
    before = stored_files(gcs)

    def upload_bomb(k: int) -> httpx.Response:
        with gcs.client() as own:  # one client per thread
            return upload(own, f"bomb{k}.yaml", bomb)

    with ThreadPoolExecutor(max_workers=4) as pool, gcs.client() as other:
        bombs = [pool.submit(upload_bomb, k) for k in range(3)]
        health = pool.submit(other.get, "/api/health")
        # generous: each answer is real work on a loaded machine, not a speed check
        answers = [f.result(timeout=120.0) for f in bombs]
        assert health.result(timeout=120.0).status_code == 200
    for r in answers:
        issue = issues_of(r)[0]
        assert "aliases" in issue["message"] and "nodes" in issue["message"]
    assert client.get("/api/health").json()["status"] == "ok"
    assert stored_files(gcs) == before


@pytest.mark.parametrize(
    ("name", "data", "field", "where"),
    [
        (
            "huge.csv",
            f"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n1,0,0,{HUGE_INT},1,0,0,0\n".encode(),
            "z",
            "line 3, column 4",
        ),
        (
            "huge.json",
            (
                '{"keyframes": [{"t": 0, "position": [0, 0, 1.5], "quat_wxyz": [1, 0, 0, 0]}, '
                f'{{"t": 4, "position": [0, {HUGE_INT}, 2], "quat_wxyz": [1, 0, 0, 0]}}]}}'
            ).encode(),
            "position",
            "keyframes[1].position[1]",
        ),
        (
            "huge.yaml",
            (
                "keyframes:\n- {t: 0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}\n"
                f"- {{t: {HUGE_INT}, position: [0, 0, 2], quat_wxyz: [1, 0, 0, 0]}}\n"
            ).encode(),
            "t",
            "keyframes[1].t",
        ),
    ],
    ids=["csv", "json", "yaml"],
)
def test_upload_4000_digit_number_422_names_the_cell(
    client: httpx.Client, name: str, data: bytes, field: str, where: str
) -> None:
    issues = issues_of(upload(client, name, data))
    assert (issues[0]["index"], issues[0]["field"]) == (1, field)
    assert where in issues[0]["message"]
    assert "4000-character number is beyond the float64 range" in issues[0]["message"]


def test_upload_csv_twenty_thousand_duplicated_columns_422(client: httpx.Client) -> None:
    issues = issues_of(upload(client, "wide.csv", wide_csv(20_000).encode()))
    assert len(issues) == 1
    assert issues[0]["field"] == "header" and "20008 columns" in issues[0]["message"]


def test_upload_150000_unknown_keys_one_issue_small_body(client: httpx.Client) -> None:
    data = many_keys_json(150_000).encode()
    assert len(data) > 2_000_000
    r = upload(client, "keys.json", data)
    issues = issues_of(r)
    assert len(issues) == 1
    assert issues[0]["field"] == "keys"
    assert "unknown keys: 'k0', 'k1'" in issues[0]["message"]
    assert "and 149990 more" in issues[0]["message"]


def test_upload_many_issues_listed_up_to_twenty_then_and_n_more(client: httpx.Client) -> None:
    # 200 rows with a non-unit quaternion, 200 with a non-number: more issues than listed
    rows = [f"{k},0,0,1.5,1.5,0,0,0" for k in range(200)]
    rows += [f"{k + 200},0,0,1.5,one,0,0,0" for k in range(200)]
    data = ("t,x,y,z,qw,qx,qy,qz\n" + "\n".join(rows) + "\n").encode()
    issues = issues_of(upload(client, "many.csv", data))
    assert len(issues) == 21
    assert issues[-1]["field"] == "issues" and issues[-1]["index"] is None
    assert issues[-1]["message"].startswith("and ")
    assert all(len(i["message"]) <= 300 for i in issues)


def test_upload_long_filename_422_message_truncated(client: httpx.Client) -> None:
    bad = b"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n"  # one keyframe
    r = upload(client, "n" * 2000 + ".csv", bad)
    assert r.status_code == 422
    assert len(r.json()["detail"]["message"]) <= 600


# ---------------------------------------------------------------------- files on disk
def test_upload_json_keeps_source_and_summary_in_separate_files(
    client: httpx.Client, gcs: GcsServer
) -> None:
    r = upload(client, "climb.json", JSON_OK)
    assert r.status_code == 201, r.text
    traj_id = r.json()["id"]
    d = Path(gcs.settings.trajectories_dir)
    assert (d / f"{traj_id}.source.json").read_bytes() == JSON_OK
    summary = json.loads((d / f"{traj_id}.summary.json").read_bytes())
    assert summary["id"] == traj_id and summary["format"] == "json"
    assert not [n for n in stored_files(gcs) if n.endswith(".tmp")]
    assert client.delete(f"/api/trajectories/{traj_id}", headers=AUTH).status_code == 204
    assert not [n for n in stored_files(gcs) if n.startswith(traj_id)]


def test_uploaded_json_trajectory_previews_and_executes_after_restart(
    tmp_path: Path, gcs_port: int, vehicle_factory: Callable[..., Any]
) -> None:
    first = GcsServer(make_settings(tmp_path, gcs_port)).start()
    try:
        with first.client() as c:
            r = upload(c, "climb.json", JSON_OK)
            assert r.status_code == 201, r.text
            traj_id = r.json()["id"]
    finally:
        first.stop()
    second = GcsServer(make_settings(tmp_path, gcs_port)).start()
    try:
        vehicle = vehicle_factory()
        second.wait_link("connected")
        with second.client() as c:
            prev = c.get(f"/api/trajectories/{traj_id}/preview", params={"n": 20})
            assert prev.status_code == 200, prev.text
            assert prev.json()["position_m"][-1] == pytest.approx([0.0, 0.0, 2.0], abs=1e-9)
            vehicle.armed = True
            wait_for(lambda: c.get("/api/state").json()["armed"], 10.0, "armed state")
            r = c.post(f"/api/trajectories/{traj_id}/execute", headers=AUTH)
            assert r.status_code == 200, r.text
            assert r.json()["trajectory_id"] == traj_id
            assert r.json()["state"] == "running"
            assert c.post("/api/executor/abort", headers=AUTH).status_code == 200
    finally:
        second.stop()


def test_stored_file_changed_on_disk_409_names_it(tmp_path: Path) -> None:
    first = GcsServer(make_settings(tmp_path, free_udp_port())).start()
    try:
        with first.client() as c:
            traj_id = upload(c, "climb.csv", CSV_OK).json()["id"]
    finally:
        first.stop()
    (tmp_path / "trajectories" / f"{traj_id}.source.csv").write_bytes(b"t,x\n1,2\n")
    second = GcsServer(make_settings(tmp_path, free_udp_port())).start()
    try:
        with second.client() as c:
            r = c.get(f"/api/trajectories/{traj_id}/preview")
            assert r.status_code == 409, r.text
            assert f"{traj_id}.source.csv" in r.json()["detail"]
            assert "upload it again" in r.json()["detail"]
    finally:
        second.stop()


def test_failed_write_leaves_no_file_and_answers_507(
    client: httpx.Client, gcs: GcsServer, monkeypatch: pytest.MonkeyPatch
) -> None:
    before = stored_files(gcs)

    def disk_full(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr("voliro_gcs.trajectories.layout.os.fsync", disk_full)
    r = upload(client, "climb.csv", CSV_OK)
    assert r.status_code == 507, r.text
    assert "No space left on device" in r.json()["detail"]
    assert stored_files(gcs) == before  # no source, no summary, no temporary file
    monkeypatch.undo()
    assert upload(client, "climb.csv", CSV_OK).status_code == 201


# ---------------------------------------------------------------------- the old layout
def old_layout_dir(directory: Path) -> dict[str, str]:
    """A data directory as the old store wrote it (``<id>.<ext>`` + ``<id>.json``)."""
    directory.mkdir(parents=True)
    ids = {"csv": "aaaaaaaaaaa1", "json": "aaaaaaaaaaa2", "corrupt": "aaaaaaaaaaa3"}
    ids["orphan"] = "aaaaaaaaaaa4"
    ids["yaml"] = "aaaaaaaaaaa5"
    for kind, fmt, data in (("csv", "csv", CSV_OK), ("json", "json", JSON_OK)):
        traj = parse_trajectory(data, fmt)  # type: ignore[arg-type]
        summary = summarise(traj, ids[kind], builtin=False, fmt=fmt, filename=f"x.{fmt}")  # type: ignore[arg-type]
        (directory / f"{ids[kind]}.{fmt}").write_bytes(data)
        # the old store wrote the summary to <id>.json: for a JSON upload, over its source
        (directory / f"{ids[kind]}.json").write_bytes(summary.model_dump_json().encode())
    yaml_text = b"keyframes:\n- {t: 0, position: [0, 0, 1.5], quat_wxyz: [1, 0, 0, 0]}\n"
    yaml_text += b"- {t: 3, position: [0, 0, 2.0], quat_wxyz: [1, 0, 0, 0]}\n"
    traj = parse_trajectory(yaml_text, "yaml")
    summary = summarise(traj, ids["yaml"], builtin=False, fmt="yaml", filename="y.yaml")
    # a migration cut short: the source already moved, the old summary still there
    (directory / f"{ids['yaml']}.source.yaml").write_bytes(yaml_text)
    (directory / f"{ids['yaml']}.json").write_bytes(summary.model_dump_json().encode())
    (directory / f"{ids['corrupt']}.json").write_bytes(b'{"id": "aaaaaaaaaaa3", "form')
    (directory / f"{ids['corrupt']}.csv").write_bytes(CSV_OK)
    (directory / f"{ids['orphan']}.csv").write_bytes(CSV_OK)
    return ids


def test_old_layout_migrated_at_start_broken_pairs_reported_and_kept(
    tmp_path: Path, gcs_port: int
) -> None:
    ids = old_layout_dir(tmp_path / "trajectories")
    d = tmp_path / "trajectories"
    untouched = {
        name: (d / name).read_bytes()
        for name in (
            f"{ids['json']}.json",
            f"{ids['corrupt']}.json",
            f"{ids['corrupt']}.csv",
            f"{ids['orphan']}.csv",
        )
    }
    server = GcsServer(make_settings(tmp_path, gcs_port)).start()
    try:
        with server.client() as c:
            listed = {t["id"] for t in c.get("/api/trajectories").json() if not t["builtin"]}
            assert listed == {ids["csv"], ids["yaml"]}
            for traj_id in (ids["csv"], ids["yaml"]):
                r = c.get(f"/api/trajectories/{traj_id}/preview", params={"n": 10})
                assert r.status_code == 200, r.text
        problems = server.services.store.problems
    finally:
        server.stop()
    assert (d / f"{ids['csv']}.source.csv").read_bytes() == CSV_OK
    assert (d / f"{ids['csv']}.summary.json").is_file()
    assert not (d / f"{ids['csv']}.json").exists() and not (d / f"{ids['csv']}.csv").exists()
    assert (d / f"{ids['yaml']}.summary.json").is_file()
    for name, data in untouched.items():
        assert (d / name).read_bytes() == data, f"{name} was changed"
    text = "\n".join(problems)
    assert len(problems) == 3, text
    assert f"{ids['json']}.json" in text and "overwritten by its summary" in text
    assert f"{ids['corrupt']}.json" in text and "not a readable summary" in text
    assert f"{ids['orphan']}.csv" in text and "no summary" in text


def test_old_layout_migration_is_idempotent(tmp_path: Path) -> None:
    ids = old_layout_dir(tmp_path / "old")
    model = VehicleModel.default()
    first = TrajectoryStore(tmp_path / "old", model)
    first.open()
    after_first = sorted(p.name for p in (tmp_path / "old").iterdir())
    second = TrajectoryStore(tmp_path / "old", model)
    second.open()
    assert sorted(p.name for p in (tmp_path / "old").iterdir()) == after_first
    assert second.problems == first.problems
    assert {s.id for s in second.list() if not s.builtin} == {ids["csv"], ids["yaml"]}
    assert second.load(ids["csv"]).duration_s == pytest.approx(4.0)


def test_stale_temporary_files_removed_at_start_orphan_source_reported(tmp_path: Path) -> None:
    d = tmp_path / "trajectories"
    d.mkdir()
    (d / ".aaaaaaaaaaa1.source.csv.0a1b2c.tmp").write_bytes(b"half a file")
    (d / "aaaaaaaaaaa2.source.csv").write_bytes(CSV_OK)  # a crash before its summary
    (d / "notes.txt").write_bytes(b"not ours")
    store = TrajectoryStore(d, VehicleModel.default())
    store.open()
    assert sorted(p.name for p in d.iterdir()) == ["aaaaaaaaaaa2.source.csv", "notes.txt"]
    assert store.problems == [
        "aaaaaaaaaaa2.source.csv has no summary (an upload cut short); left as it is"
    ]
    assert not [s for s in store.list() if not s.builtin]
