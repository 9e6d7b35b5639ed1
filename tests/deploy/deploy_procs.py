"""Process helpers of the deploy tests: servers started and always ended, and polling a
container healthcheck script until it passes (free ports: ``_support.ports``)."""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

from _support.waiting import wait_for
from deploy_checks import REPO

GCS_CHECK = REPO / "docker" / "gcs_healthcheck.py"
SIM_CHECK = REPO / "docker" / "sim_healthcheck.py"
START_TIMEOUT_S = 90.0  # first start imports numba-compiled modules on a shared 2-core box
GCS_MAIN = [sys.executable, "-c", "import sys, voliro_gcs.cli as m; sys.exit(m.main())"]
SIM_MAIN = [sys.executable, "-c", "import sys, voliro_sim.cli as m; sys.exit(m.main())"]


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
    def running() -> None:
        if server.proc.poll() is not None:
            raise AssertionError(
                f"server exited with {server.proc.returncode}: {server.log_tail()}"
            )

    wait_for(
        lambda: run_check(Path(check[0]), *check[1:], env=env) == 0,
        START_TIMEOUT_S,
        f"{check[0]} to pass",
        poll_s=0.5,
        check=running,
        detail=server.log_tail,
    )
