"""The containers' healthcheck scripts, run against real servers on loopback ports.

docker/gcs_healthcheck.py must pass against a running `voliro-gcs serve` and fail on a closed
port or a server that is not the ground station; docker/sim_healthcheck.py must pass against a
running `voliro-sim run` and fail when no vehicle answers.
"""

from __future__ import annotations

import contextlib
import http.server
import importlib.util
import os
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from deploy_checks import REPO

GCS_CHECK = REPO / "docker" / "gcs_healthcheck.py"
SIM_CHECK = REPO / "docker" / "sim_healthcheck.py"
START_TIMEOUT_S = 90.0  # first start imports numba-compiled modules on a shared 2-core box


def free_port(kind: int = socket.SOCK_STREAM) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def run_check(script: Path, *args: str, env: dict[str, str] | None = None) -> int:
    result = subprocess.run(
        [sys.executable, str(script), *args],
        capture_output=True,
        text=True,
        timeout=30,
        env=env or dict(os.environ),
    )
    return result.returncode


@contextlib.contextmanager
def http_server(body: bytes, path: str = "/api/health") -> Iterator[int]:
    class Handler(http.server.BaseHTTPRequestHandler):
        def do_GET(self) -> None:
            status = 200 if self.path == path else 404
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.end_headers()
            self.wfile.write(body)

        def log_message(self, *args: object) -> None:
            pass

    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), Handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield int(server.server_address[1])
    finally:
        server.shutdown()
        server.server_close()


@contextlib.contextmanager
def process(argv: list[str], env: dict[str, str]) -> Iterator[subprocess.Popen[bytes]]:
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_healthy(proc: subprocess.Popen[bytes], check: list[str], env: dict[str, str]) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            stderr = proc.stderr.read().decode() if proc.stderr else ""
            raise AssertionError(f"server exited with {proc.returncode}: {stderr[-2000:]}")
        if run_check(Path(check[0]), *check[1:], env=env) == 0:
            return
        time.sleep(0.5)
    raise AssertionError(f"{check[0]} never passed within {START_TIMEOUT_S} s")


# ----------------------------------------------------------------------------- ground station
def test_gcs_healthcheck_closed_port_unhealthy() -> None:
    port = free_port()
    assert run_check(GCS_CHECK, f"http://127.0.0.1:{port}/api/health") == 1


def test_gcs_healthcheck_answer_without_status_unhealthy() -> None:
    with http_server(b'{"hello": "world"}') as port:
        assert run_check(GCS_CHECK, f"http://127.0.0.1:{port}/api/health") == 1


def test_gcs_healthcheck_port_from_environment_used() -> None:
    with http_server(b'{"status": "ok"}') as port:
        env = {**os.environ, "VOLIRO_GCS_PORT": str(port)}
        assert run_check(GCS_CHECK, env=env) == 0
        env["VOLIRO_GCS_PORT"] = str(free_port())
        assert run_check(GCS_CHECK, env=env) == 1


@pytest.mark.slow
def test_gcs_healthcheck_real_ground_station_healthy(tmp_path: Path) -> None:
    if importlib.util.find_spec("voliro_gcs.app") is None:
        pytest.skip("voliro_gcs.app is not there yet")
    api_port, viser_port = free_port(), free_port()
    mavlink_port = free_port(socket.SOCK_DGRAM)
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    # The same configuration path as the container: settings from VOLIRO_GCS_* variables.
    env |= {
        "VOLIRO_GCS_HOST": "127.0.0.1",
        "VOLIRO_GCS_PORT": str(api_port),
        "VOLIRO_GCS_VISER_PORT": str(viser_port),
        "VOLIRO_GCS_DATA_DIR": str(tmp_path / "data"),
        "VOLIRO_GCS_LINK": f"udpin://127.0.0.1:{mavlink_port}",
    }
    argv = [sys.executable, "-c", "import sys, voliro_gcs.cli as m; sys.exit(m.main())", "serve"]
    with process(argv, env) as proc:
        wait_healthy(proc, [str(GCS_CHECK)], env)
    assert (tmp_path / "data" / "token").is_file(), "the token is generated into the data dir"


# ----------------------------------------------------------------------------- simulator
def test_sim_healthcheck_no_vehicle_unhealthy() -> None:
    port = free_port(socket.SOCK_DGRAM)
    assert run_check(SIM_CHECK, f"127.0.0.1:{port}") == 1


@pytest.mark.slow
def test_sim_healthcheck_real_simulator_healthy(tmp_path: Path) -> None:
    if importlib.util.find_spec("voliro_sim.commands.run") is None:
        pytest.skip("`voliro-sim run` is not there yet")
    ports = [free_port(socket.SOCK_DGRAM) for _ in range(4)]
    api_bind_port = ports[0]
    argv = [
        sys.executable,
        "-c",
        "import sys, voliro_sim.cli as m; sys.exit(m.main())",
        "run",
        "--api-bind-port",
        str(api_bind_port),
        "--gcs-bind-port",
        str(ports[1]),
        "--api-port",
        str(ports[2]),
        "--gcs-port",
        str(ports[3]),
        "--log-dir",
        str(tmp_path / "logs"),
    ]
    env = dict(os.environ)
    with process(argv, env) as proc:
        wait_healthy(proc, [str(SIM_CHECK), f"127.0.0.1:{api_bind_port}"], env)
