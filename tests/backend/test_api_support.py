"""Test harness (no tests here): the real ground-station app under a real uvicorn on free ports.

``GcsServer`` runs ``create_app(settings)`` in a uvicorn server thread bound to 127.0.0.1 on a
pre-bound free socket, so parallel test runs never collide, and stops it cleanly.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx
import uvicorn
from voliro_gcs.app import create_app
from voliro_gcs.settings import Settings

TOKEN = "test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def free_tcp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


def wait_until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Poll ``predicate`` until true; AssertionError naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} not within {timeout_s} s")


def make_settings(data_dir: Path, link_port: int, **overrides: Any) -> Settings:
    values: dict[str, Any] = {
        "link": f"udpin://127.0.0.1:{link_port}",
        "host": "127.0.0.1",
        "port": 0,
        "viser_port": free_tcp_port(),
        "data_dir": data_dir,
        "token": TOKEN,
        "viser_enabled": False,
    }
    values.update(overrides)
    return Settings(**values)


class GcsServer:
    """The app under uvicorn in a thread; ``url`` is its base URL once started."""

    def __init__(self, settings: Settings) -> None:
        self.settings = settings
        self.app = create_app(settings)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self._sock.bind(("127.0.0.1", 0))
        self.port: int = self._sock.getsockname()[1]
        self.url = f"http://127.0.0.1:{self.port}"
        config = uvicorn.Config(
            self.app, log_level="warning", lifespan="on", ws="websockets-sansio"
        )
        self.server = uvicorn.Server(config)
        self._thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self._sock]}, daemon=True
        )

    def start(self, timeout_s: float = 20.0) -> GcsServer:
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if not self._thread.is_alive():
                raise RuntimeError("the ground station failed to start (see the log above)")
            if time.monotonic() > deadline:
                raise TimeoutError("the ground station did not start")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        self.server.should_exit = True
        self._thread.join(10.0)
        self._sock.close()

    @property
    def services(self) -> Any:
        return self.app.state.services

    def client(self) -> httpx.Client:
        return httpx.Client(base_url=self.url, timeout=60.0)

    def wait_link(self, state: str, timeout_s: float = 10.0) -> None:
        deadline = time.monotonic() + timeout_s
        with self.client() as c:
            while time.monotonic() < deadline:
                if c.get("/api/health").json()["link"]["state"] == state:
                    return
                time.sleep(0.05)
        raise TimeoutError(f"link did not become {state!r} within {timeout_s} s")
