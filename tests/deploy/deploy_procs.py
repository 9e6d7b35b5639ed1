"""Process helpers of the deploy tests: free loopback ports, servers started and always ended,
and polling a container healthcheck script until it passes."""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

from deploy_checks import REPO

GCS_CHECK = REPO / "docker" / "gcs_healthcheck.py"
SIM_CHECK = REPO / "docker" / "sim_healthcheck.py"
START_TIMEOUT_S = 90.0  # first start imports numba-compiled modules on a shared 2-core box
GCS_MAIN = [sys.executable, "-c", "import sys, voliro_gcs.cli as m; sys.exit(m.main())"]
SIM_MAIN = [sys.executable, "-c", "import sys, voliro_sim.cli as m; sys.exit(m.main())"]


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


class Server:
    def __init__(self, proc: subprocess.Popen[bytes], log_path: Path) -> None:
        self.proc = proc
        self.log_path = log_path

    def log_tail(self) -> str:
        return self.log_path.read_text(errors="replace")[-3000:]


@contextlib.contextmanager
def process(argv: list[str], env: dict[str, str]) -> Iterator[Server]:
    """Run `argv` (output to a file, so a full pipe can never block it); end it on exit."""
    with tempfile.TemporaryDirectory() as tmp:
        log_path = Path(tmp) / "output.log"
        with log_path.open("wb") as log:
            proc = subprocess.Popen(argv, env=env, stdout=log, stderr=subprocess.STDOUT)
            try:
                yield Server(proc, log_path)
            finally:
                proc.terminate()
                try:
                    proc.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()


def wait_healthy(server: Server, check: list[str], env: dict[str, str]) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        if server.proc.poll() is not None:
            raise AssertionError(
                f"server exited with {server.proc.returncode}: {server.log_tail()}"
            )
        if run_check(Path(check[0]), *check[1:], env=env) == 0:
            return
        time.sleep(0.5)
    raise AssertionError(f"{check[0]} never passed within {START_TIMEOUT_S} s: {server.log_tail()}")
