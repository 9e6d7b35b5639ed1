"""The ground station installed alone (`uv pip install ./core ./backend`), as on a field laptop.

A fresh venv gets the core and the backend only: no simulator, no numba (docs/architecture.md).
Every voliro_gcs module imports there, and its `voliro-gcs serve` flies against a simulator
started from the workspace venv: the vehicle connects and its telemetry flows.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path
from typing import Any

import pytest
from _support.ports import free_port
from deploy_checks import REPO
from deploy_procs import SIM_MAIN, process

pytestmark = pytest.mark.slow

UV = shutil.which("uv")
INSTALL_TIMEOUT_S = 600.0  # wheels come from uv's cache, or from PyPI on a cold cache
CONNECT_TIMEOUT_S = 180.0  # the simulator's first start loads (or compiles) its numba kernels
ABSENT = ("voliro_sim", "numba", "llvmlite")

IMPORT_ALL = """
import importlib, json, pkgutil, voliro_core, voliro_gcs
names = []
for package in (voliro_core, voliro_gcs):
    for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
        importlib.import_module(info.name)
        names.append(info.name)
print(json.dumps(names))
"""


def clean_env() -> dict[str, str]:
    """This environment without the workspace venv's or the ground station's settings."""
    return {
        k: v
        for k, v in os.environ.items()
        if k not in ("VIRTUAL_ENV", "PYTHONPATH") and not k.startswith("VOLIRO_GCS_")
    } | {"UV_PYTHON_DOWNLOADS": "never"}


@pytest.fixture(scope="module")
def gcs_venv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if UV is None:
        pytest.skip("uv is not on PATH")
    venv = tmp_path_factory.mktemp("gcs-only") / "venv"
    env = clean_env()
    for argv in (
        [UV, "venv", str(venv), "--python", sys.executable],
        [UV, "pip", "install", "--python", str(venv / "bin" / "python"),
         str(REPO / "core"), str(REPO / "backend")],
    ):  # fmt: skip
        result = subprocess.run(
            argv, env=env, capture_output=True, text=True, timeout=INSTALL_TIMEOUT_S
        )
        assert result.returncode == 0, result.stderr
    return venv


def venv_python(venv: Path, code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [str(venv / "bin" / "python"), "-c", code],
        env=clean_env(),
        capture_output=True,
        text=True,
        timeout=300,
        cwd=venv,  # python -c puts its working directory on sys.path: not the repository
    )


def test_gcs_only_venv_has_neither_simulator_nor_numba(gcs_venv: Path) -> None:
    result = venv_python(
        gcs_venv,
        "import importlib.util, json; "
        f"print(json.dumps([m for m in {list(ABSENT)!r} if importlib.util.find_spec(m)]))",
    )
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout) == []


def test_gcs_only_venv_imports_every_module(gcs_venv: Path) -> None:
    result = venv_python(gcs_venv, IMPORT_ALL)
    assert result.returncode == 0, result.stderr
    names = json.loads(result.stdout)
    assert "voliro_gcs.app" in names and "voliro_gcs.commands.serve" in names
    assert "voliro_core.analysis.envelope" in names


def get_json(url: str) -> Any:
    with urllib.request.urlopen(url, timeout=10) as response:
        return json.loads(response.read())


def test_gcs_only_venv_serves_the_simulated_vehicle(gcs_venv: Path, tmp_path: Path) -> None:
    gcs_bind, gcs_push, api_push = (free_port(socket.SOCK_DGRAM) for _ in range(3))
    api_port, viser_port = free_port(), free_port()
    sim_cmd = [
        *SIM_MAIN, "run", "--bind-host", "127.0.0.1", "--gcs-bind-port", str(gcs_bind),
        "--gcs2-port", "0",
        "--api-bind-port", "0", "--gcs-port", str(gcs_push), "--api-port", str(api_push),
        "--no-logs",
    ]  # fmt: skip
    gcs_cmd = [
        str(gcs_venv / "bin" / "voliro-gcs"), "serve",
        "--link", f"udpout://127.0.0.1:{gcs_bind}", "--host", "127.0.0.1",
        "--port", str(api_port), "--viser-port", str(viser_port),
        "--data-dir", str(tmp_path / "data"),
    ]  # fmt: skip
    base = f"http://127.0.0.1:{api_port}/api"
    with process(sim_cmd, dict(os.environ)) as sim, process(gcs_cmd, clean_env()) as gcs:
        deadline = time.monotonic() + CONNECT_TIMEOUT_S
        first: dict[str, Any] | None = None
        state: dict[str, Any] = {}
        while time.monotonic() < deadline:
            for server, name in ((sim, "simulator"), (gcs, "ground station")):
                code = server.proc.poll()
                assert code is None, f"the {name} exited with {code}: {server.log_tail()}"
            try:
                state = get_json(f"{base}/state")
            except OSError:  # not listening yet
                time.sleep(0.5)
                continue
            if state["link"]["state"] == "connected" and state["position_m"] is not None:
                if first is None:
                    first = state
                elif state["time_s"] > first["time_s"]:
                    break
            time.sleep(0.5)
        assert first is not None, f"the vehicle never connected ({state}): {gcs.log_tail()}"
        assert state["time_s"] > first["time_s"], "connected, but the vehicle's time stood still"
        assert state["link"]["autopilot"] is not None
        assert get_json(f"{base}/health")["link"]["state"] == "connected"
