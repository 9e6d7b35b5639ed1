"""`make run`: the simulator and the ground station, and one block saying where to go.

Starts ``voliro-sim run`` (sending to the ground station's link port) and ``voliro-gcs serve``,
waits until the API answers ``/api/health`` and the 3D view accepts connections, then prints
one block: the app's URL, the API token and the file it is in (on every start, not only the
first), the 3D view's URL, how to stop. Ctrl-C (SIGINT) or SIGTERM ends both programs.

Not a package module: it only launches the two programs as the operator would (the ground
station never imports the simulator), so it lives here and not in either package.
Extra arguments for either program: ``--sim-arg=--speed=0.5``, ``--gcs-arg=--log-level=warning``.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path
from types import FrameType

START_TIMEOUT_S = 300.0  # the first start compiles the simulator's flight code (numba)
POLL_S = 0.25
STOP_TIMEOUT_S = 20.0
TOKEN_FILE_NAME = "token"  # voliro_gcs.settings.TOKEN_FILE_NAME (not imported: see above)
GCS_MAIN = "import sys, voliro_gcs.cli as m; sys.exit(m.main())"
SIM_MAIN = "import sys, voliro_sim.cli as m; sys.exit(m.main())"


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--host", default="127.0.0.1", help="bind address of the API and 3D view")
    p.add_argument("--port", type=int, default=8000, help="API and app port")
    p.add_argument("--viser-port", type=int, default=8080, help="3D view port")
    p.add_argument("--data-dir", type=Path, default=Path("data"))
    p.add_argument("--link-port", type=int, default=14560, help="UDP port of the GCS's link")
    p.add_argument("--no-sim", action="store_true", help="the ground station only")
    p.add_argument("--sim-arg", action="append", default=[], help="extra voliro-sim run arg")
    p.add_argument("--gcs-arg", action="append", default=[], help="extra voliro-gcs serve arg")
    return p.parse_args(argv)


def browse_host(host: str) -> str:
    """The host to put in a URL for a bind address (a wildcard is this machine)."""
    return "127.0.0.1" if host in ("0.0.0.0", "::", "") else host


def api_health(url: str) -> dict[str, object] | None:
    try:
        with urllib.request.urlopen(f"{url}api/health", timeout=2.0) as r:
            body = json.loads(r.read())
            return body if isinstance(body, dict) else None
    except (OSError, ValueError, urllib.error.URLError):
        return None


def app_served(url: str) -> bool:
    """Whether the browser app is there (GET / answers 200; 404 when frontend/dist is missing)."""
    try:
        with urllib.request.urlopen(url, timeout=2.0) as r:
            return bool(r.status == 200)
    except (OSError, urllib.error.URLError):
        return False


def listening(host: str, port: int) -> bool:
    try:
        with socket.create_connection((host, port), timeout=1.0):
            return True
    except OSError:
        return False


def token_line(data_dir: Path, gcs_args: list[str]) -> str:
    path = data_dir / TOKEN_FILE_NAME
    configured = any(a.startswith(("--token", "--config")) for a in gcs_args) or bool(
        os.environ.get("VOLIRO_GCS_TOKEN") or os.environ.get("VOLIRO_GCS_CONFIG")
    )
    if not configured and path.is_file():
        return f"{path.read_text(encoding='utf-8').strip()}   (saved in {path})"
    return "as configured (--token, VOLIRO_GCS_TOKEN or the config file; not printed)"


def banner(args: argparse.Namespace, health: dict[str, object], app_ok: bool = True) -> str:
    host = browse_host(args.host)
    link = health.get("link")
    link_state = link.get("state", "?") if isinstance(link, dict) else "?"
    rows = [
        ("Open", f"http://{host}:{args.port}/"),
        *([] if app_ok else [("", "the browser app is not built: run `make frontend`")]),
        ("Token", token_line(args.data_dir, args.gcs_arg)),
        ("", "paste it into the app's token box to control the vehicle"),
        ("3D view", f"http://{host}:{args.viser_port}/  (also inside the Live page)"),
        ("Vehicle", f"udpin://127.0.0.1:{args.link_port}, link {link_state}"
         + ("" if link_state == "connected" else " (the Live page shows when it connects)")),
        ("Stop", "Ctrl-C (ends the simulator and the ground station)"),
    ]
    rule = "=" * 72
    body = "\n".join(f"  {k + ':' if k else '':<9}{v}" for k, v in rows)
    return f"\n{rule}\n  VoliroX ground station is ready\n{body}\n{rule}\n"


def start(args: argparse.Namespace) -> list[tuple[str, subprocess.Popen[bytes]]]:
    procs: list[tuple[str, subprocess.Popen[bytes]]] = []
    if not args.no_sim:
        sim = [sys.executable, "-c", SIM_MAIN, "run", "--gcs2-port", str(args.link_port)]
        procs.append(("simulator", subprocess.Popen([*sim, *args.sim_arg])))
    gcs = [
        sys.executable, "-c", GCS_MAIN, "serve",
        "--link", f"udpin://127.0.0.1:{args.link_port}", "--host", args.host,
        "--port", str(args.port), "--viser-port", str(args.viser_port),
        "--data-dir", str(args.data_dir),
    ]  # fmt: skip
    procs.append(("ground station", subprocess.Popen([*gcs, *args.gcs_arg])))
    return procs


def stop(procs: list[tuple[str, subprocess.Popen[bytes]]]) -> None:
    for _, proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)  # uvicorn and the simulator shut down cleanly
    deadline = time.monotonic() + STOP_TIMEOUT_S
    for _, proc in procs:
        try:
            proc.wait(max(0.1, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def wait_ready(
    args: argparse.Namespace, procs: list[tuple[str, subprocess.Popen[bytes]]]
) -> dict[str, object] | None:
    """The API's health once the API and the 3D view listen; None if a program exited."""
    url = f"http://{browse_host(args.host)}:{args.port}/"
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        for name, proc in procs:
            if proc.poll() is not None:
                print(f"run: the {name} exited with {proc.returncode}", file=sys.stderr)
                return None
        health = api_health(url)
        if health is not None and listening(browse_host(args.host), args.viser_port):
            return health
        time.sleep(POLL_S)
    print(f"run: nothing answered on {url} within {START_TIMEOUT_S:.0f} s", file=sys.stderr)
    return None


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    procs = start(args)

    def on_signal(signum: int, frame: FrameType | None) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, on_signal)
    # Explicitly: started with SIGINT ignored (a background job of a shell without job control
    # ignores it, and Python then installs no KeyboardInterrupt), Ctrl-C must still stop both.
    signal.signal(signal.SIGINT, on_signal)
    try:
        health = wait_ready(args, procs)
        if health is None:
            return 1
        app_ok = app_served(f"http://{browse_host(args.host)}:{args.port}/")
        print(banner(args, health, app_ok), flush=True)
        while all(proc.poll() is None for _, proc in procs):
            time.sleep(POLL_S)
        ended = [f"the {n} exited with {p.returncode}" for n, p in procs if p.poll() is not None]
        print(f"run: {'; '.join(ended)}; stopping", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 0
    finally:
        stop(procs)


if __name__ == "__main__":
    sys.exit(main())
