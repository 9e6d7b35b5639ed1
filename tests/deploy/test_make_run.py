"""`make run`'s launcher (scripts/run_stack.py, what the Makefile's run target runs): nothing
is printed before the app and the 3D view listen, then one block with the URL (which
answers), the token on every start with its file, the 3D view's URL and how to stop; Ctrl-C
ends both programs."""

from __future__ import annotations

import http.client
import os
import signal
import subprocess
import sys
import threading
import urllib.request
from pathlib import Path

import pytest
from _support.ports import free_tcp_port, free_udp_port
from deploy_checks import REPO

SCRIPT = REPO / "scripts" / "run_stack.py"
READY_TIMEOUT_S = 300.0  # the simulator compiles its flight code on a shared 2-core box
STOP_TIMEOUT_S = 60.0


class Launcher:
    """scripts/run_stack.py on free ports, its output collected line by line."""

    def __init__(self, data_dir: Path, frontend: Path) -> None:
        self.port, self.viser_port = free_tcp_port(), free_tcp_port()
        link, qgc, api = free_udp_port(), free_udp_port(), free_udp_port()
        sim_args = [
            "--gcs-port", str(qgc), "--api-port", str(api), "--gcs-bind-port", "0",
            "--api-bind-port", "0", "--gcs2-bind-port", "0", "--no-logs",
        ]  # fmt: skip
        # Started with SIGINT ignored, as a background job of a shell without job control
        # starts it (ignored stays ignored across exec): Ctrl-C must stop it all the same.
        ignoring_sigint = (
            "import os, signal, sys; signal.signal(signal.SIGINT, signal.SIG_IGN); "
            "os.execv(sys.executable, [sys.executable, *sys.argv[1:]])"
        )
        argv = [
            sys.executable, "-c", ignoring_sigint, str(SCRIPT), "--port", str(self.port),
            "--viser-port", str(self.viser_port), "--data-dir", str(data_dir),
            "--link-port", str(link), *(f"--sim-arg={a}" for a in sim_args),
            f"--gcs-arg=--frontend-dir={frontend}",
        ]  # fmt: skip
        env = {k: v for k, v in os.environ.items() if not k.startswith("VOLIRO_GCS_")}
        self.proc = subprocess.Popen(
            argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, errors="replace",
            env=env, start_new_session=True,
        )  # fmt: skip
        self.lines: list[str] = []
        self.block_seen = threading.Event()
        self.url_answered_when_printed: bool | None = None
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            if "  Open:" in line and self.url_answered_when_printed is None:
                url = line.split("Open:", 1)[1].strip()
                self.url_answered_when_printed = answers(url)
            self.lines.append(line)
            if line.startswith("  Stop:"):
                self.block_seen.set()

    @property
    def output(self) -> str:
        return "".join(self.lines)

    def stop(self) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)  # Ctrl-C
        try:
            return self.proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            # what each process of the group was doing (state D: blocked in the kernel), and
            # what they printed, so that a hang says where it is
            group = subprocess.run(
                ["ps", "-o", "pid,stat,etime,wchan:20,args", "-g", str(self.proc.pid)],
                capture_output=True, text=True, check=False,
            ).stdout  # fmt: skip
            os.killpg(self.proc.pid, signal.SIGKILL)
            self.proc.wait()
            raise AssertionError(
                f"the launcher did not stop within {STOP_TIMEOUT_S:.0f} s of Ctrl-C:\n{group}\n"
                f"its output:\n{self.output[-3000:]}"
            ) from None


def answers(url: str) -> bool:
    try:
        with urllib.request.urlopen(url, timeout=5.0) as r:
            return bool(r.status == 200)
    # any failure is an answer of "no": the reader that calls this must go on draining the
    # launcher's pipe, or the programs block writing their logs to it and Ctrl-C hangs
    except (OSError, http.client.HTTPException, ValueError):
        return False


def run_until_block(data_dir: Path) -> tuple[Launcher, int]:
    frontend = data_dir.parent / "frontend"  # a built app stand-in: / answers without npm
    frontend.mkdir(exist_ok=True)
    (frontend / "index.html").write_text("<!doctype html><title>VoliroX</title>")
    launcher = Launcher(data_dir, frontend)
    try:
        ready = launcher.block_seen.wait(READY_TIMEOUT_S)
        assert ready, f"no ready block within {READY_TIMEOUT_S:.0f} s:\n{launcher.output[-3000:]}"
    finally:
        code = launcher.stop()
    return launcher, code


@pytest.mark.slow
def test_make_run_prints_the_block_once_listening_and_the_token_on_every_start(
    tmp_path: Path,
) -> None:
    data_dir = tmp_path / "data"
    first, code = run_until_block(data_dir)
    assert code == 0, first.output[-3000:]
    out = first.output
    token = (data_dir / "token").read_text().strip()
    assert first.url_answered_when_printed, out[-3000:]
    assert f"http://127.0.0.1:{first.port}/" in out
    assert f"3D view: http://127.0.0.1:{first.viser_port}/" in out
    assert f"Token:   {token}   (saved in {data_dir / 'token'})" in out
    assert "Ctrl-C" in out
    assert out.count("VoliroX ground station is ready") == 1
    # the second start (token already saved) prints it again
    second, code = run_until_block(data_dir)
    assert code == 0
    assert f"Token:   {token}" in second.output
    assert second.url_answered_when_printed
    # Ctrl-C ended the ground station with the launcher
    assert not answers(f"http://127.0.0.1:{second.port}/api/health")
