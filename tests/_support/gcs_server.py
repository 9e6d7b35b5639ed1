"""The real ground-station app under a real uvicorn on free ports (no tests here).

``GcsServer`` runs ``create_app(settings)`` in a uvicorn server thread bound to 127.0.0.1 on a
pre-bound free socket, so parallel test runs never collide, and stops it cleanly.
``make_settings`` gives the settings of such a server: a link on a given UDP port, the test
token, no viser unless asked.
"""

from __future__ import annotations

import socket
import threading
from pathlib import Path
from typing import Any

import httpx
import uvicorn
from voliro_gcs.app import create_app
from voliro_gcs.commands.serve import WS_PER_MESSAGE_DEFLATE
from voliro_gcs.settings import Settings

from _support.ports import free_tcp_port
from _support.waiting import wait_for

TOKEN = "test-token-0123456789"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def make_settings(data_dir: Path, link_port: int, **overrides: Any) -> Settings:
    values: dict[str, Any] = {
        "link": f"udpin://127.0.0.1:{link_port}",
        "host": "127.0.0.1",
        "port": 0,
        "viser_port": free_tcp_port(),
        "data_dir": data_dir,
        "token": TOKEN,
        "viser_enabled": False,
        # The flights of the tests run in real time on a shared, often loaded machine: a clock
        # below 0.75x is the load's, not a defect. The refusal's own test sets it.
        "min_vehicle_clock_rate": 0.0,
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
            self.app,
            log_level="warning",
            lifespan="on",
            ws="websockets-sansio",
            ws_per_message_deflate=WS_PER_MESSAGE_DEFLATE,  # as `voliro-gcs serve` runs
        )
        self.server = uvicorn.Server(config)
        self._thread = threading.Thread(
            target=self.server.run, kwargs={"sockets": [self._sock]}, daemon=True
        )

    def start(self, timeout_s: float = 20.0) -> GcsServer:
        self._thread.start()

        def alive() -> None:
            if not self._thread.is_alive():
                raise RuntimeError("the ground station failed to start (see the log above)")

        wait_for(lambda: self.server.started, timeout_s, "the ground station's start", check=alive)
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

    def wait_vehicle(self, peer: Any, timeout_s: float = 10.0) -> None:
        """Until the link is connected to ``peer`` (a FakeVehicle): a new peer on another port
        becomes the vehicle only after the previous one's link is lost (Security model)."""
        link = self.services.link
        wait_for(
            lambda: link.link_state == "connected" and link.vehicle_address == peer.address,
            timeout_s,
            f"the link pinned to the vehicle at {peer.address}",
        )

    def wait_link(self, state: str, timeout_s: float = 10.0) -> None:
        """Until /api/health reports the link ``state``; a TimeoutError if not."""
        with self.client() as c:
            wait_for(
                lambda: c.get("/api/health").json()["link"]["state"] == state,
                timeout_s,
                f"the link to become {state!r}",
            )
