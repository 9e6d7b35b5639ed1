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
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
from _support.ports import free_tcp_port, free_udp_port
from deploy_procs import (
    GCS_CHECK,
    GCS_MAIN,
    SIM_CHECK,
    SIM_MAIN,
    process,
    run_check,
    wait_healthy,
)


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


# ----------------------------------------------------------------------------- ground station
def test_gcs_healthcheck_closed_port_unhealthy() -> None:
    port = free_tcp_port()
    assert run_check(GCS_CHECK, f"http://127.0.0.1:{port}/api/health") == 1


def test_gcs_healthcheck_answer_without_status_unhealthy() -> None:
    with http_server(b'{"hello": "world"}') as port:
        assert run_check(GCS_CHECK, f"http://127.0.0.1:{port}/api/health") == 1


def test_gcs_healthcheck_port_from_environment_used() -> None:
    with http_server(b'{"status": "ok"}') as port:
        env = {**os.environ, "VOLIRO_GCS_PORT": str(port)}
        assert run_check(GCS_CHECK, env=env) == 0
        env["VOLIRO_GCS_PORT"] = str(free_tcp_port())
        assert run_check(GCS_CHECK, env=env) == 1


@pytest.mark.slow
def test_gcs_healthcheck_real_ground_station_healthy(tmp_path: Path) -> None:
    if importlib.util.find_spec("voliro_gcs.app") is None:
        pytest.skip("voliro_gcs.app is not there yet")
    api_port, viser_port = free_tcp_port(), free_tcp_port()
    mavlink_port = free_udp_port()
    env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
    # The same configuration path as the container: settings from VOLIRO_GCS_* variables.
    env |= {
        "VOLIRO_GCS_HOST": "127.0.0.1",
        "VOLIRO_GCS_PORT": str(api_port),
        "VOLIRO_GCS_VISER_PORT": str(viser_port),
        "VOLIRO_GCS_DATA_DIR": str(tmp_path / "data"),
        "VOLIRO_GCS_LINK": f"udpin://127.0.0.1:{mavlink_port}",
    }
    argv = [*GCS_MAIN, "serve"]
    with process(argv, env) as proc:
        wait_healthy(proc, [str(GCS_CHECK)], env)
    assert (tmp_path / "data" / "token").is_file(), "the token is generated into the data dir"


# ----------------------------------------------------------------------------- simulator
def test_sim_healthcheck_no_vehicle_unhealthy() -> None:
    port = free_udp_port()
    assert run_check(SIM_CHECK, f"127.0.0.1:{port}") == 1


@pytest.mark.slow
def test_sim_healthcheck_real_simulator_healthy(tmp_path: Path) -> None:
    if importlib.util.find_spec("voliro_sim.commands.run") is None:
        pytest.skip("`voliro-sim run` is not there yet")
    ports = [free_udp_port() for _ in range(4)]
    api_bind_port = ports[0]
    argv = [
        *SIM_MAIN,
        "run",
        "--api-bind-port",
        str(api_bind_port),
        "--gcs2-port",
        "0",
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
