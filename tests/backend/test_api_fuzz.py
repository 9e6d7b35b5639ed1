"""Auth and bad input on every mutating endpoint: 401/403, then wrong types, missing fields,
malformed and huge bodies. Every answer must be a 4xx with a readable ``detail``, never a 500,
and a rejected request must leave nothing behind.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from test_api_support import AUTH, GcsServer, free_udp_port, make_settings

JSON_AUTH = {**AUTH, "content-type": "application/json"}
# (method, path, a valid-looking JSON body or None) for every mutating endpoint of docs/api.md
MUTATING: list[tuple[str, str, Any]] = [
    ("POST", "/api/commands/arm", None),
    ("POST", "/api/commands/disarm", None),
    ("POST", "/api/commands/takeoff", {"altitude_m": 1.5}),
    ("POST", "/api/commands/land", None),
    ("POST", "/api/commands/hold", None),
    ("PUT", "/api/params/MPC_XY_VEL_MAX", {"value": 5.0}),
    ("POST", "/api/trajectories", None),
    ("DELETE", "/api/trajectories/0123456789ab", None),
    ("POST", "/api/trajectories/hover/execute", None),
    ("POST", "/api/trajectories/hover/show", None),
    ("POST", "/api/executor/abort", None),
    ("POST", "/api/recording/start", None),
    ("POST", "/api/recording/stop", None),
    ("DELETE", "/api/flights/some-flight", None),
    ("POST", "/api/vehicle/logs/0/download", None),
]
JSON_BODY_ENDPOINTS = [
    ("POST", "/api/commands/takeoff"),
    ("POST", "/api/commands/arm"),
    ("PUT", "/api/params/MPC_XY_VEL_MAX"),
]
WRONG_BODIES: list[Any] = [
    {"altitude_m": "high", "value": "x"},
    {"altitude_m": None, "value": None},
    {"altitude_m": [1, 2], "value": {"a": 1}},
    {"altitude_m": -3.0, "value": True},
    {"altitude_m": 1e308 * 10, "value": 1e400},
    {"unexpected": 1},
    [],
    "a string",
    12,
]
RAW_BODIES: list[bytes] = [
    b"{",
    b"not json at all",
    b"\xff\xfe\x00garbage",
    b'{"altitude_m": NaN, "value": Infinity}',
    b'{"altitude_m": 1' + b"0" * 5000 + b"}",
]


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    data_dir = tmp_path_factory.mktemp("gcs-fuzz")
    server = GcsServer(make_settings(data_dir, free_udp_port())).start()
    yield server
    server.stop()


def assert_clear_4xx(r: httpx.Response, *expected: int) -> None:
    where = f"{r.request.method} {r.request.url}"
    assert 400 <= r.status_code < 500, f"{where}: {r.status_code} {r.text}"
    if expected:
        assert r.status_code in expected, f"{r.request.url}: {r.status_code} {r.text}"
    detail = r.json()["detail"]
    if isinstance(detail, dict):
        assert detail["message"]
    else:
        assert isinstance(detail, str) and len(detail) > 5, detail


def send(client: httpx.Client, method: str, path: str, **kwargs: Any) -> httpx.Response:
    return client.request(method, path, **kwargs)


# ---------------------------------------------------------------------- auth
@pytest.mark.parametrize(("method", "path", "body"), MUTATING)
def test_api_fuzz_no_token_401(client: httpx.Client, method: str, path: str, body: Any) -> None:
    r = send(client, method, path, json=body)
    assert_clear_4xx(r, 401)
    assert r.headers.get("www-authenticate") == "Bearer"


@pytest.mark.parametrize(("method", "path", "body"), MUTATING)
def test_api_fuzz_wrong_token_403(client: httpx.Client, method: str, path: str, body: Any) -> None:
    r = send(client, method, path, json=body, headers={"Authorization": "Bearer wrong-token"})
    assert_clear_4xx(r, 403)


@pytest.mark.parametrize("header", ["Basic dXNlcjpwYXNz", "Bearer", "bearer\tx", "token abc", ""])
def test_api_fuzz_malformed_authorization_401(client: httpx.Client, header: str) -> None:
    r = client.post("/api/commands/arm", headers={"Authorization": header})
    assert_clear_4xx(r, 401)


def test_api_fuzz_reads_need_no_token(client: httpx.Client) -> None:
    for path in ("/api/health", "/api/state", "/api/trajectories", "/api/executor", "/api/flights"):
        assert client.get(path).status_code == 200, path


# ---------------------------------------------------------------------- JSON bodies
@pytest.mark.parametrize(("method", "path"), JSON_BODY_ENDPOINTS)
@pytest.mark.parametrize("body", WRONG_BODIES, ids=lambda b: json.dumps(b)[:30])
def test_api_fuzz_wrong_types_4xx(
    client: httpx.Client, method: str, path: str, body: Any
) -> None:
    raw = json.dumps(body, allow_nan=True).encode()
    r = send(client, method, path, content=raw, headers=JSON_AUTH)
    assert_clear_4xx(r)


@pytest.mark.parametrize(("method", "path"), JSON_BODY_ENDPOINTS)
@pytest.mark.parametrize("raw", RAW_BODIES, ids=lambda b: repr(b[:12]))
def test_api_fuzz_malformed_json_4xx(
    client: httpx.Client, method: str, path: str, raw: bytes
) -> None:
    r = send(client, method, path, content=raw, headers=JSON_AUTH)
    assert_clear_4xx(r)


def test_api_fuzz_missing_value_names_field(client: httpx.Client) -> None:
    r = client.put("/api/params/MPC_XY_VEL_MAX", headers=AUTH, json={})
    assert_clear_4xx(r, 422)
    assert "value" in r.json()["detail"]


def test_api_fuzz_takeoff_altitude_type_named(client: httpx.Client) -> None:
    r = client.post("/api/commands/takeoff", headers=AUTH, json={"altitude_m": "high"})
    assert_clear_4xx(r, 422)
    assert "altitude_m" in r.json()["detail"]


@pytest.mark.parametrize(
    ("method", "path", "body"),
    [m for m in MUTATING if m[1] != "/api/trajectories"],  # uploads: test_api_fuzz_upload_*
)
def test_api_fuzz_huge_body_413(client: httpx.Client, method: str, path: str, body: Any) -> None:
    huge = b'{"value": "' + b"x" * (256 * 1024) + b'"}'
    r = send(client, method, path, content=huge, headers=JSON_AUTH)
    assert_clear_4xx(r, 413)


def test_api_fuzz_huge_body_without_content_length_413(client: httpx.Client) -> None:
    def chunks() -> Iterator[bytes]:
        yield b'{"value": "'
        for _ in range(64):
            yield b"x" * 8192
        yield b'"}'

    r = client.put(
        "/api/params/MPC_XY_VEL_MAX",
        content=chunks(),
        headers={**AUTH, "content-type": "application/json"},
    )
    assert_clear_4xx(r, 413)


# ---------------------------------------------------------------------- path and query params
@pytest.mark.parametrize(
    ("method", "path"),
    [
        ("PUT", "/api/params/THIS_NAME_IS_TOO_LONG"),
        ("PUT", "/api/params/bad%20name"),
        ("POST", "/api/vehicle/logs/-1/download"),
        ("POST", "/api/vehicle/logs/abc/download"),
        ("POST", "/api/vehicle/logs/99999999/download"),
        ("POST", "/api/commands/selfdestruct"),
        ("POST", "/api/trajectories/..%2F..%2Fetc/execute"),
        ("DELETE", "/api/trajectories/%00"),
        ("DELETE", "/api/flights/..%2Fcatalog"),
    ],
)
def test_api_fuzz_bad_path_params_4xx(client: httpx.Client, method: str, path: str) -> None:
    r = send(client, method, path, headers=AUTH, json={"value": 1.0})
    assert_clear_4xx(r)


@pytest.mark.parametrize(
    "path",
    [
        "/api/trajectories/hover/preview?n=0",
        "/api/trajectories/hover/preview?n=abc",
        "/api/trajectories/hover/preview?n=1000000000",
        "/api/analysis/maps?n=-1",
        "/api/analysis/maps?n=1e9",
        "/api/trajectories/no-such/preview",
    ],
)
def test_api_fuzz_bad_query_4xx(client: httpx.Client, path: str) -> None:
    assert_clear_4xx(client.get(path))


# ---------------------------------------------------------------------- uploads
def trajectory_files(gcs: GcsServer) -> list[str]:
    d = Path(gcs.settings.trajectories_dir)
    return sorted(p.name for p in d.iterdir()) if d.is_dir() else []


GOOD_CSV = b"t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0\n3,0,0,2.0,1,0,0,0\n"
BAD_UPLOADS: list[tuple[str, bytes]] = [
    ("empty.csv", b""),
    ("blank.csv", b"   \n\n"),
    ("garbage.csv", bytes(range(256)) * 4),
    ("latin1.csv", "t,x,y,z,qw,qx,qy,qz\n0,0,0,1.5,1,0,0,0 \xe9\n".encode("latin-1")),
    ("noheader.csv", b"0,0,0,1.5,1,0,0,0\n"),
    ("shortrow.csv", b"t,x,y,z,qw,qx,qy,qz\n0,0,0\n"),
    ("nan.csv", b"t,x,y,z,qw,qx,qy,qz\n0,nan,0,1.5,1,0,0,0\n1,0,0,1.5,1,0,0,0\n"),
    ("backwards.csv", b"t,x,y,z,qw,qx,qy,qz\n1,0,0,1.5,1,0,0,0\n0,0,0,1.5,1,0,0,0\n"),
    ("list.json", b"[1, 2, 3]"),
    ("deep.json", b"[" * 100000 + b"]" * 100000),
    ("wrong.json", b'{"keyframes": [{"t": "zero"}]}'),
    ("bad.yaml", b"keyframes: [unclosed"),
    ("alias.yaml", b"a: &a [1,2]\nb: *a\nkeyframes: *a\n"),
    ("trajectory", GOOD_CSV),
    ("t.exe", GOOD_CSV),
]


@pytest.mark.parametrize(("name", "data"), BAD_UPLOADS, ids=[n for n, _ in BAD_UPLOADS])
def test_api_fuzz_upload_bad_file_422_nothing_stored(
    client: httpx.Client, gcs: GcsServer, name: str, data: bytes
) -> None:
    before = trajectory_files(gcs)
    r = client.post("/api/trajectories", headers=AUTH, files={"file": (name, data)})
    assert_clear_4xx(r, 422)
    assert trajectory_files(gcs) == before


def test_api_fuzz_upload_wrong_field_name_422(client: httpx.Client) -> None:
    r = client.post("/api/trajectories", headers=AUTH, files={"upload": ("t.csv", GOOD_CSV)})
    assert_clear_4xx(r, 422)
    assert "file" in r.json()["detail"]


def test_api_fuzz_upload_json_instead_of_multipart_422(client: httpx.Client) -> None:
    r = client.post("/api/trajectories", headers=AUTH, json={"file": "t,x,y"})
    assert_clear_4xx(r, 422)


def test_api_fuzz_upload_over_limit_413_nothing_stored(
    client: httpx.Client, gcs: GcsServer
) -> None:
    before = trajectory_files(gcs)
    big = b"t,x,y,z,qw,qx,qy,qz\n" + b"0,0,0,1.5,1,0,0,0\n" * (6 * 1024 * 1024 // 18)
    r = client.post("/api/trajectories", headers=AUTH, files={"file": ("big.csv", big)})
    assert_clear_4xx(r, 413)
    assert trajectory_files(gcs) == before


def test_api_fuzz_upload_good_file_after_bad_ones_201(client: httpx.Client) -> None:
    r = client.post("/api/trajectories", headers=AUTH, files={"file": ("ok.csv", GOOD_CSV)})
    assert r.status_code == 201, r.text
