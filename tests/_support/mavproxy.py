"""MAVProxy from PyPI (``mavproxy.py``) driven through its console (no tests here).

``MavProxy`` runs MAVProxy on a pipe, one command a line as a user types them, with its state
and telemetry logs in a test directory; a thread collects what it prints, and ``expect`` waits
for a line matching a pattern. Used by tests/sim/test_mavproxy.py (connect, params, modes,
arming, takeoff, and missions with ``wp``).
"""

from __future__ import annotations

import contextlib
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from types import TracebackType
from typing import Any

from pymavlink import mavutil

from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for

STOP_TIMEOUT_S = 20.0
# The simulator compiles its flight code before it sends anything (minutes on a cold cache and
# a busy machine); MAVProxy waits for the first HEARTBEAT.
START_TIMEOUT_S = 240.0


def mavproxy_command() -> list[str]:
    """How to start MAVProxy: its console script, else the module from this interpreter."""
    script = Path(sys.executable).with_name("mavproxy.py")
    if script.exists():
        return [sys.executable, str(script)]
    found = shutil.which("mavproxy.py")
    if found is None:
        raise RuntimeError("mavproxy.py is not installed (dev dependency `mavproxy`)")
    return [sys.executable, found]


class MavProxy:
    """MAVProxy with ``--master=udpin:127.0.0.1:PORT`` (the vehicle sends there)."""

    def __init__(self, listen_port: int, state_dir: Path) -> None:
        state_dir.mkdir(parents=True, exist_ok=True)
        self.cmd = [
            *mavproxy_command(),
            f"--master=udpin:127.0.0.1:{listen_port}",
            "--state-basedir", str(state_dir),
            "--logfile", str(state_dir / "mav.tlog"),
        ]  # fmt: skip
        self.proc: subprocess.Popen[str] | None = None
        self.lines: list[str] = []
        self._lock = threading.Lock()
        self._reader: threading.Thread | None = None

    def start(self) -> MavProxy:
        self.proc = subprocess.Popen(
            self.cmd,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
        )
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()
        return self

    def _read(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            with self._lock:
                self.lines.append(line.rstrip("\n"))

    def send(self, command: str) -> int:
        """Type one console command; returns the output line count before it (for ``expect``)."""
        assert self.proc is not None and self.proc.stdin is not None
        with self._lock:
            mark = len(self.lines)
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        return mark

    def output(self, since: int = 0) -> list[str]:
        with self._lock:
            return self.lines[since:]

    def expect(self, pattern: str, timeout_s: float, since: int = 0) -> re.Match[str]:
        """The first output line from ``since`` on matching ``pattern`` (a regex)."""
        rx = re.compile(pattern)

        def found() -> re.Match[str] | None:
            for line in self.output(since):
                m = rx.search(line)
                if m is not None:
                    return m
            return None

        return wait_for(
            found,
            timeout_s,
            f"MAVProxy printing /{pattern}/",
            check=self._check_running,
            detail=lambda: "its output:\n" + "\n".join(self.output(since)[-40:]),
        )

    def _check_running(self) -> None:
        if self.proc is not None and self.proc.poll() is not None:
            raise RuntimeError(
                f"MAVProxy exited with {self.proc.returncode}:\n" + "\n".join(self.output()[-40:])
            )

    def stop(self) -> None:
        if self.proc is None:
            return
        if self.proc.poll() is None:
            try:
                assert self.proc.stdin is not None
                self.proc.stdin.write("exit\n")
                self.proc.stdin.flush()
                self.proc.stdin.close()
            except (BrokenPipeError, OSError):
                pass
            deadline = time.monotonic() + STOP_TIMEOUT_S
            while self.proc.poll() is None and time.monotonic() < deadline:
                time.sleep(0.1)
            if self.proc.poll() is None:
                self.proc.send_signal(signal.SIGINT)
                try:
                    self.proc.wait(5.0)
                except subprocess.TimeoutExpired:
                    self.proc.kill()
                    self.proc.wait()
        if self._reader is not None:
            self._reader.join(5.0)

    def __enter__(self) -> MavProxy:
        return self.start()

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()


@contextlib.contextmanager
def mavproxy_flying_sim(workdir: Path) -> Iterator[tuple[MavProxy, Any, SimRun]]:
    """A `voliro-sim run` whose GCS link sends to MAVProxy, and a pymavlink watcher on its API
    link (to read the vehicle back independently of MAVProxy); MAVProxy has detected the
    vehicle when this yields. All three stopped on exit."""
    mp_port, api_port = free_udp_port(), free_udp_port()
    watcher = mavutil.mavlink_connection(f"udpin:127.0.0.1:{api_port}", source_system=254)
    sim = SimRun(mp_port, api_port).start()
    mp = MavProxy(mp_port, workdir / "mavproxy").start()
    try:
        mp.expect(r"Detected vehicle 1:1", START_TIMEOUT_S)
        yield mp, watcher, sim
    finally:
        mp.stop()
        sim.stop()
        watcher.close()
