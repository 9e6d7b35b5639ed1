"""The app's web baseline under a real uvicorn: Host allowlist (DNS rebinding gets 400 on REST,
WebSocket and static files), security headers (CSP with frame-ancestors 'none'), and an access
log without query strings (`voliro-gcs serve` itself, its log captured)."""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
import websockets.sync.client as ws_client
from _support.gcs_server import GcsServer, make_settings
from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for
from voliro_gcs.settings import Settings

SECRET = "s3cret-token-in-a-query"
REBINDING_HOST = "evil.example"


@pytest.fixture(scope="module")
def gcs(tmp_path_factory: pytest.TempPathFactory) -> Iterator[GcsServer]:
    tmp = tmp_path_factory.mktemp("web")
    frontend = tmp / "dist"
    (frontend / "assets").mkdir(parents=True)
    (frontend / "index.html").write_text("<!doctype html><title>VoliroX</title>")
    (frontend / "assets" / "app.js").write_text("console.log('x')")
    settings = make_settings(
        tmp / "data", free_udp_port(), frontend_dir=frontend, viser_enabled=True,
        allowed_hosts=["gcs.lab.example"],
    )  # fmt: skip
    server = GcsServer(settings).start()
    yield server
    server.stop()


def get(gcs: GcsServer, path: str, host: str | None = None) -> httpx.Response:
    headers = {"Host": host} if host else {}
    return httpx.get(f"{gcs.url}{path}", headers=headers, timeout=30.0)


# ---------------------------------------------------------------------- Host allowlist
@pytest.mark.parametrize("path", ["/api/health", "/api/state", "/", "/assets/app.js", "/flights"])
def test_api_web_rebinding_host_gets_400_on_rest_and_static(gcs: GcsServer, path: str) -> None:
    assert get(gcs, path).status_code == 200
    for host in (REBINDING_HOST, f"{REBINDING_HOST}:{gcs.port}", "127.0.0.1.evil.example"):
        r = get(gcs, path, host)
        assert r.status_code == 400, (path, host)
        assert r.text == "Invalid host header"


def test_api_web_rebinding_host_gets_400_on_websocket(gcs: GcsServer) -> None:
    url = f"ws://127.0.0.1:{gcs.port}/api/ws/telemetry"
    with ws_client.connect(url, open_timeout=10) as ws:  # the loopback name: accepted
        assert '"link"' in str(ws.recv(timeout=10))
    with socket.create_connection(("127.0.0.1", gcs.port), timeout=10.0) as sock:
        sock.sendall(
            f"GET /api/ws/telemetry HTTP/1.1\r\nHost: {REBINDING_HOST}:{gcs.port}\r\n"
            "Upgrade: websocket\r\nConnection: Upgrade\r\n"
            "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n"
            f"Origin: http://{REBINDING_HOST}:{gcs.port}\r\n\r\n".encode()
        )
        assert sock.recv(4096).startswith(b"HTTP/1.1 400 ")


def test_api_web_loopback_names_and_configured_hosts_accepted(gcs: GcsServer) -> None:
    for host in ("127.0.0.1", "localhost", f"localhost:{gcs.port}", "[::1]", "gcs.lab.example"):
        assert get(gcs, "/api/health", host).status_code == 200, host
    health = get(gcs, "/api/health", "gcs.lab.example").json()
    assert health["viser_url"].startswith("http://gcs.lab.example:")


def test_api_web_settings_default_hosts_are_loopback_plus_bound_host(tmp_path: Path) -> None:
    assert Settings().resolved_allowed_hosts == ["127.0.0.1", "localhost", "::1"]
    lan = Settings(host="192.168.1.20", allowed_hosts=["gcs.local"])
    assert lan.resolved_allowed_hosts[3:] == ["192.168.1.20", "gcs.local"]
    assert "0.0.0.0" not in Settings(host="0.0.0.0").resolved_allowed_hosts
    with pytest.raises(ValueError, match=re.escape("allowed_hosts entry 'evil*.com'")):
        Settings(allowed_hosts=["evil*.com"])
    with pytest.raises(ValueError, match=re.escape("allowed_origins entry 'gcs.local:8000'")):
        Settings(allowed_origins=["gcs.local:8000"])


# ---------------------------------------------------------------------- headers
def test_api_web_security_headers_on_app_and_api(gcs: GcsServer) -> None:
    view_port = gcs.services.scene.port
    for path in ("/", "/api/state", "/assets/app.js", "/api/nope"):
        r = get(gcs, path)
        csp = r.headers["content-security-policy"]
        assert "frame-ancestors 'none'" in csp, path
        assert "script-src 'self';" in csp and "default-src 'self'" in csp
        assert f"frame-src http://127.0.0.1:{view_port}" in csp  # the 3D view's iframe
        assert r.headers["x-content-type-options"] == "nosniff"
        assert r.headers["referrer-policy"] == "no-referrer"
    # the frame source follows the host the browser used, as /api/health's viser_url does
    csp = get(gcs, "/", "localhost").headers["content-security-policy"]
    assert f"frame-src http://localhost:{view_port}" in csp
    csp = get(gcs, "/", "[::1]").headers["content-security-policy"]  # no IPv6 source in CSP
    assert f"frame-src http://*:{view_port}" in csp
    docs = get(gcs, "/api/docs")
    assert docs.status_code == 200
    assert "https://cdn.jsdelivr.net" in docs.headers["content-security-policy"]
    assert "frame-ancestors 'none'" in docs.headers["content-security-policy"]


# ---------------------------------------------------------------------- logs
def test_api_web_access_log_has_no_query_strings(tmp_path: Path) -> None:
    port, view_port = free_tcp_port(), free_tcp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    proc = subprocess.Popen(
        [
            sys.executable, "-m", "voliro_gcs.cli", "serve",
            "--link", f"udpin://127.0.0.1:{free_udp_port()}", "--port", str(port),
            "--viser-port", str(view_port), "--data-dir", str(tmp_path), "--token", SECRET,
            "--log-level", "info",
        ],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    base = f"http://127.0.0.1:{port}"
    try:
        wait_for(
            lambda: httpx.get(f"{base}/api/health", timeout=2.0).status_code == 200,
            60.0,
            "serve to come up",
            poll_s=0.2,
            retry_on=(httpx.TransportError,),
        )
        assert httpx.get(f"{base}/api/state?token={SECRET}", timeout=10.0).status_code == 200
        url = f"ws://127.0.0.1:{port}/api/ws/telemetry?token={SECRET}&rate_hz=5"
        with ws_client.connect(url, open_timeout=10) as ws:
            ws.recv(timeout=10)
    finally:
        proc.terminate()
        out, _ = proc.communicate(timeout=120)  # a loaded machine: shutdown joins the workers
    assert '"GET /api/state HTTP/1.1" 200' in out, out  # the access log is on...
    assert '"WebSocket /api/ws/telemetry" [accepted]' in out, out
    assert SECRET not in out, out  # ...and without the query strings
    assert "rate_hz" not in out, out
