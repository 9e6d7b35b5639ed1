"""`voliro-sim run` in a subprocess on ports a test chooses (no tests here).

``SimRun`` starts the simulator with every link's remote port given (or off), every local port
free (0), and stops it with SIGINT; ``stdout_lines`` collects its startup banner, read by a
thread so a full pipe never blocks it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from types import TracebackType

STOP_TIMEOUT_S = 60.0


class SimRun:
    """``voliro-sim run --gcs-port G --api-port A --gcs2-port G2`` (0: no second GCS link)."""

    def __init__(
        self,
        gcs_port: int,
        api_port: int,
        gcs2_port: int = 0,
        *,
        speed: float = 1.0,
        log_dir: Path | None = None,
        env: dict[str, str] | None = None,
        extra: tuple[str, ...] = (),
    ) -> None:
        self.cmd = [
            sys.executable, "-m", "voliro_sim.cli", "run",
            "--host", "127.0.0.1",
            "--gcs-port", str(gcs_port), "--api-port", str(api_port),
            "--gcs2-port", str(gcs2_port),
            "--gcs-bind-port", "0", "--api-bind-port", "0", "--gcs2-bind-port", "0",
            "--speed", f"{speed:g}",
            *(["--log-dir", str(log_dir)] if log_dir is not None else ["--no-logs"]),
            *extra,
        ]  # fmt: skip
        self.env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
        self.proc: subprocess.Popen[str] | None = None
        self.stdout_lines: list[str] = []
        self._reader: threading.Thread | None = None

    def start(self) -> SimRun:
        self.proc = subprocess.Popen(
            self.cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=self.env,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            self.stdout_lines.append(line.rstrip("\n"))

    def check_running(self) -> None:
        """Raise with the output if the simulator exited (for ``wait_for(check=...)``)."""
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(
                f"voliro-sim run exited with {self.proc.returncode}: {self.output()}"
            )

    def output(self) -> str:
        return "\n".join(self.stdout_lines)

    def stop(self) -> int | None:
        if self.proc is None:
            return None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self._reader is not None:
            self._reader.join(5.0)
        return self.proc.returncode

    def __enter__(self) -> SimRun:
        return self.start()

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
