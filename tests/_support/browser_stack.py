"""The real services for the browser tests (tests/e2e) and benchmarks/bench_frontend.py.

Starts `voliro-sim run` and `voliro-gcs serve` as subprocesses on free loopback ports, waits for
the ground station to see the vehicle, and launches Debian's Chromium through Playwright.
`missing_piece()` names what is not there yet (command, browser, built frontend), so callers
can skip with that precise reason instead of failing obscurely; ``running_stack`` is the
module fixtures' start and stop, skipping or failing (``refuse_missing``) with that reason.
"""

from __future__ import annotations

import contextlib
import os
import shutil
import subprocess
import sys
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import httpx

from _support.ports import free_tcp_port, free_udp_port
from _support.waiting import wait_for as _wait_for

REPO = Path(__file__).resolve().parents[2]
FRONTEND_DIST = REPO / "frontend" / "dist"
# Test runs write screenshots under artifacts/ (ignored by git); `make screenshots` runs the
# journey with VOLIRO_UPDATE_SCREENSHOTS=1 to refresh the ones the docs show.
UPDATE_DOC_SCREENSHOTS = os.environ.get("VOLIRO_UPDATE_SCREENSHOTS") == "1"
SCREENSHOTS = REPO / ("docs/screenshots" if UPDATE_DOC_SCREENSHOTS else "artifacts/screenshots")
CHROMIUM = Path(os.environ.get("CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--enable-unsafe-swiftshader",
]
TOKEN = "TESTTOKEN"
VIEWPORT = {"width": 1366, "height": 860}  # a laptop screen
STARTUP_TIMEOUT_S = 180.0  # first start compiles the simulator's numba kernels


def _command(name: str) -> list[str]:
    """The console script from this venv (fast), else through uv."""
    script = Path(sys.executable).parent / name
    if script.exists():
        return [str(script)]
    uv = shutil.which("uv") or str(Path.home() / ".local/bin/uv")
    return [uv, "run", "--frozen", name]


def _help_ok(cmd: list[str]) -> str | None:
    try:
        r = subprocess.run([*cmd, "--help"], capture_output=True, text=True, timeout=120, cwd=REPO)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"`{' '.join(cmd)} --help` could not run: {exc}"
    if r.returncode != 0:
        last = (r.stderr.strip().splitlines() or ["(no output)"])[-1]
        return f"`{' '.join(cmd[-2:])} --help` exits {r.returncode}: {last}"
    return None


def missing_piece() -> str | None:
    """None when everything the browser tests need exists, else what is missing, in words."""
    if not CHROMIUM.exists():
        return f"{CHROMIUM} is missing (run `make chromium`: apt-get install chromium)"
    if not (FRONTEND_DIST / "index.html").exists():
        return "frontend/dist is not built (run `make frontend`)"
    for name, sub, flags in (
        ("voliro-sim", "run", ("--gcs-port", "--api-port", "--speed")),
        ("voliro-gcs", "serve", ("--link", "--port", "--viser-port", "--data-dir", "--token")),
    ):
        cmd = [*_command(name), sub]
        why = _help_ok(cmd)
        if why:
            return f"`{name} {sub}` is not runnable yet: {why}"
        out = subprocess.run(
            [*cmd, "--help"], capture_output=True, text=True, timeout=120, cwd=REPO
        ).stdout
        absent = [f for f in flags if f not in out]
        if absent:
            return f"`{name} {sub}` lacks the option(s) {', '.join(absent)}"
    return None


@dataclass
class Stack:
    api_url: str
    viser_port: int
    data_dir: Path
    token: str
    procs: dict[str, subprocess.Popen[bytes]] = field(default_factory=dict)
    logs: dict[str, Path] = field(default_factory=dict)

    def client(self) -> httpx.Client:
        return httpx.Client(
            base_url=self.api_url, timeout=10.0, headers={"Authorization": f"Bearer {self.token}"}
        )

    def state(self) -> dict[str, Any]:
        r = httpx.get(f"{self.api_url}/api/state", timeout=5.0)
        r.raise_for_status()
        return dict(r.json())

    def log_tail(self, lines: int = 30) -> str:
        out = []
        for name, path in self.logs.items():
            text = path.read_text(errors="replace").splitlines()[-lines:] if path.exists() else []
            out.append(f"--- {name} ({path}) ---\n" + "\n".join(text))
        return "\n".join(out)

    def check_running(self, during: str = "") -> None:
        """RuntimeError naming the service that exited (and what was awaited), with the logs."""
        for name, p in self.procs.items():
            if p.poll() is not None:
                waiting = f" while waiting for {during}" if during else ""
                raise RuntimeError(f"{name} exited with {p.returncode}{waiting}\n{self.log_tail()}")

    def stop(self, name: str) -> None:
        p = self.procs.pop(name, None)
        if p is None or p.poll() is not None:
            return
        p.terminate()
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=5)

    def stop_all(self) -> None:
        for name in ("gcs", "sim"):
            self.stop(name)


def wait_for(
    predicate: Any, timeout_s: float, what: str, stack: Stack | None = None, poll_s: float = 0.25
) -> Any:
    """``_support.waiting.wait_for`` for the services: errors of ``predicate()`` mean "not yet"
    (a service starting, a page element not drawn); with ``stack``, a service that exits ends
    the wait at once and the timeout's message carries the services' logs."""
    return _wait_for(
        predicate,
        timeout_s,
        what,
        poll_s=poll_s,
        retry_on=(Exception,),
        check=(lambda: stack.check_running(what)) if stack else None,
        detail=stack.log_tail if stack else None,
    )


def start_stack(workdir: Path, speed: float = 1.0, sim_args: tuple[str, ...] = ()) -> Stack:
    """Simulator + ground station on free ports; returns once the link is connected.
    ``sim_args``: more options of `voliro-sim run` (a vehicle ``--config``, say)."""
    gcs_udp = free_udp_port()
    sim_api_udp = free_udp_port()
    api_port = free_tcp_port()
    viser_port = free_tcp_port()
    data_dir = workdir / "data"
    data_dir.mkdir(parents=True, exist_ok=True)
    stack = Stack(
        api_url=f"http://127.0.0.1:{api_port}",
        viser_port=viser_port,
        data_dir=data_dir,
        token=TOKEN,
    )
    # the simulator flies in real time on a loaded machine: no refusal for a slow clock here
    # (the warning still shows; the refusal has its own test in test_vehicle_messages)
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "VOLIRO_GCS_MIN_VEHICLE_CLOCK_RATE": "0"}
    cmds = {
        "gcs": [
            *_command("voliro-gcs"),
            "serve",
            "--link",
            f"udpin://127.0.0.1:{gcs_udp}",
            "--port",
            str(api_port),
            "--viser-port",
            str(viser_port),
            "--data-dir",
            str(data_dir),
            "--token",
            TOKEN,
            "--frontend-dir",
            str(FRONTEND_DIST),
        ],
        "sim": [
            *_command("voliro-sim"),
            "run",
            "--gcs-port",
            str(gcs_udp),
            "--api-port",
            str(sim_api_udp),
            # the vehicle's own ports: any free one, so parallel runs never collide
            "--gcs2-port",
            "0",
            "--gcs-bind-port",
            "0",
            "--api-bind-port",
            "0",
            "--log-dir",
            str(workdir / "sim-logs"),
            "--speed",
            str(speed),
            *sim_args,
        ],
    }
    try:
        for name, cmd in cmds.items():
            log = workdir / f"{name}.log"
            stack.logs[name] = log
            with log.open("wb") as fh:
                stack.procs[name] = subprocess.Popen(
                    cmd, stdout=fh, stderr=subprocess.STDOUT, cwd=REPO, env=env
                )
        wait_for(
            lambda: httpx.get(f"{stack.api_url}/api/health", timeout=2.0).status_code == 200,
            STARTUP_TIMEOUT_S,
            "the ground station API",
            stack,
        )
        wait_for(
            lambda: (
                stack.state()["link"]["state"] == "connected"
                and stack.state()["position_m"] is not None
            ),
            STARTUP_TIMEOUT_S,
            "the vehicle link (link.state connected, position reported)",
            stack,
        )
    except BaseException:
        stack.stop_all()
        raise
    return stack


def refuse_missing(why: str) -> None:
    """Fail with ``why`` under VOLIRO_REQUIRE_BROWSER=1 (`make test` installs everything, so
    there a missing piece is a failure), else skip with it."""
    import pytest  # here: benchmarks/bench_frontend.py imports this module without pytest

    if os.environ.get("VOLIRO_REQUIRE_BROWSER") == "1":
        pytest.fail(why)
    pytest.skip(why)


@contextlib.contextmanager
def running_stack(workdir: Path, who: str, sim_args: tuple[str, ...] = ()) -> Iterator[Stack]:
    """``start_stack`` at real time for ``who`` (a test's words), stopped on exit; fails or skips
    (``refuse_missing``) when a piece is missing."""
    why = missing_piece()
    if why:
        refuse_missing(f"{who} needs the real services: {why}")
    stack = start_stack(workdir, speed=1.0, sim_args=sim_args)
    try:
        yield stack
    finally:
        stack.stop_all()


@contextlib.contextmanager
def browser_context(playwright: Any, user_data_dir: Path, isolate: list[str] | None = None) -> Any:
    """A fresh persistent Chromium context (Debian's browser; never a downloaded one).

    `isolate`: origins to render in their own process (the viser view: its software WebGL
    would otherwise run on the app's main thread, as both are on 127.0.0.1).
    """
    extra = [f"--isolate-origins={','.join(isolate)}"] if isolate else []
    ctx = playwright.chromium.launch_persistent_context(
        str(user_data_dir),
        executable_path=str(CHROMIUM),
        args=[*CHROMIUM_ARGS, *extra],
        headless=True,
        viewport=VIEWPORT,
        accept_downloads=True,
    )
    try:
        yield ctx
    finally:
        ctx.close()


def shot(page: Any, name: str, full_page: bool = True, timeout_ms: float = 30_000) -> Path:
    """Save a screenshot of `page` as <SCREENSHOTS>/<name>.png (the docs show docs/screenshots)."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page, timeout=timeout_ms)
    return path
