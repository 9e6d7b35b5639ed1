"""Who may use the 3D view: its gate refuses foreign Hosts and Origins at the handshake, and
viewers cannot change what other viewers see (no editable fields, no share tunnel).

The viser server and its gate run for real on free ports; browsers are stood in for by raw
websocket clients of viser's protocol (the ``websockets`` package, a viser dependency), which
can send any Origin and any client message, as a hostile page or script could.
"""

from __future__ import annotations

import math
import socket
import time
from collections.abc import Iterator

import httpx
import msgspec
import numpy as np
import pytest
import viser
import websockets.sync.client as ws_client
from _support.waiting import wait_for
from voliro_core.model import VehicleModel
from voliro_gcs.scene import SceneInput, VehicleScene, ViewAccess, scene_input_from_state
from voliro_gcs.scene.gate import HostAllowlist, OriginPolicy
from voliro_gcs.state.models import ArmState, BatteryState, RotorState, VehicleState
from websockets.exceptions import InvalidStatus
from websockets.typing import Subprotocol

MODEL = VehicleModel.default()
APP_PORT = 8123  # the app's port the view is told about (nothing listens there)
PROTOCOL = [Subprotocol(f"viser-v{viser.__version__}")]  # what viser's web client sends


@pytest.fixture(scope="module")
def scene() -> Iterator[VehicleScene]:
    s = VehicleScene(MODEL, "127.0.0.1", 0, access=ViewAccess(app_port=APP_PORT))
    s.start()
    yield s
    s.stop()


def ws_url(scene: VehicleScene) -> str:
    return f"ws://127.0.0.1:{scene.port}/"


def received_bytes(scene: VehicleScene, origin: str | None, seconds: float = 1.0) -> bytes:
    """Everything a viewer connecting with ``origin`` receives in ``seconds``."""
    got = b""
    with ws_client.connect(
        ws_url(scene),
        subprotocols=PROTOCOL,
        origin=origin,
        open_timeout=10,  # type: ignore[arg-type]
    ) as ws:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                frame = ws.recv(timeout=0.2)
            except TimeoutError:
                continue
            got += frame if isinstance(frame, bytes) else frame.encode()
    return got


def send_as_viewer(scene: VehicleScene, *messages: dict[str, object]) -> None:
    """Connect as a viewer from the view's own origin and send viser client messages."""
    with ws_client.connect(
        ws_url(scene), subprotocols=PROTOCOL, origin=f"http://127.0.0.1:{scene.port}"
    ) as ws:
        for m in messages:
            ws.send(msgspec.msgpack.encode(m))
        time.sleep(0.5)  # the server handles them before the connection closes


# ---------------------------------------------------------------------- Origin and Host
def test_scene_access_foreign_origin_refused_at_handshake(scene: VehicleScene) -> None:
    for origin in (
        "http://evil.example",
        f"http://evil.example:{scene.port}",  # a DNS-rebinding page on the view's port
        "http://127.0.0.1:9",  # another local web app
        "null",  # a sandboxed frame or file:// page
    ):
        with pytest.raises(InvalidStatus) as refused:
            received_bytes(scene, origin)
        assert refused.value.response.status_code == 403, origin
        assert b"not allowed" in refused.value.response.body


def test_scene_access_own_and_app_origins_accepted_and_get_the_scene(scene: VehicleScene) -> None:
    for origin in (
        f"http://127.0.0.1:{scene.port}",  # the view's own page (the iframe)
        f"http://localhost:{scene.port}",
        f"http://127.0.0.1:{APP_PORT}",  # the app's pages
        None,  # not a browser (browsers always send Origin)
    ):
        assert len(received_bytes(scene, origin)) > 1000, origin  # the scene (compressed)


def test_scene_access_foreign_host_gets_400_on_page_and_websocket(scene: VehicleScene) -> None:
    url = f"http://127.0.0.1:{scene.port}/"
    page = httpx.get(url, timeout=10.0)
    assert page.status_code == 200
    assert "frame-ancestors" in page.headers["content-security-policy"]
    assert f"127.0.0.1:{APP_PORT}" in page.headers["content-security-policy"]
    assert "[" not in page.headers["content-security-policy"]  # CSP has no IPv6 sources
    assert page.headers["x-content-type-options"] == "nosniff"
    rebound = httpx.get(url, headers={"Host": f"evil.example:{scene.port}"}, timeout=10.0)
    assert rebound.status_code == 400
    assert rebound.text == "Invalid host header"
    # the WebSocket handshake a rebinding page's browser sends, byte for byte
    with socket.create_connection(("127.0.0.1", scene.port), timeout=10.0) as sock:
        sock.sendall(
            b"GET / HTTP/1.1\r\nHost: evil.example\r\nUpgrade: websocket\r\n"
            b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
            b"Sec-WebSocket-Version: 13\r\nOrigin: http://evil.example\r\n"
            b"Sec-WebSocket-Protocol: " + PROTOCOL[0].encode() + b"\r\n\r\n"
        )
        assert sock.recv(4096).startswith(b"HTTP/1.1 400 ")


def test_scene_access_lan_host_allowed_only_when_configured() -> None:
    lan = HostAllowlist.of(["127.0.0.1", "::1", "*.lab.example", "192.168.1.20"])
    assert lan.allows("192.168.1.20") and lan.allows("gcs.lab.example")
    assert lan.allows("[::1]")  # as a Host header writes it
    assert not lan.allows("lab.example.evil") and not lan.allows("192.168.1.21")
    policy = OriginPolicy(lan, frozenset({8000, 8080}), frozenset({"https://proxy.example"}))
    assert policy.allows("http://192.168.1.20:8080") and policy.allows("https://proxy.example")
    assert not policy.allows("http://192.168.1.20:3000")  # an allowed host, another service
    assert not policy.allows("ftp://192.168.1.20:8080")


# ---------------------------------------------------------------------- read-only viewers
def test_scene_access_viewer_cannot_edit_the_status_others_see(scene: VehicleScene) -> None:
    scene.update(busy_input())
    status = scene._status
    assert status is not None
    shown = status.content
    uuid = status._impl.uuid
    send_as_viewer(
        scene,
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"_markdown": "Mode: HACKED"}},
        {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"visible": False}},
    )
    assert status.content == shown  # what the server holds and replays to every viewer
    scene.update(busy_input())  # and the next update re-asserts it
    assert status.content == shown and status.visible


def test_scene_access_viewer_cannot_open_a_share_tunnel(scene: VehicleScene) -> None:
    server = scene.server
    assert server is not None
    before = server.share_requests_refused  # type: ignore[attr-defined]
    send_as_viewer(scene, {"type": "ShareUrlRequest"})
    wait_for(
        lambda: server.share_requests_refused > before,  # type: ignore[attr-defined]
        10.0,
        "the share request to be refused",
    )


# ---------------------------------------------------------------------- bad values
def test_scene_non_finite_state_draws_as_not_reported_without_throwing(
    scene: VehicleScene,
) -> None:
    nan, inf = math.nan, math.inf
    state = VehicleState(
        position_m=[nan, 0.0, 1.0],
        quat_wxyz=[nan, 0.0, 0.0, 0.0],
        rotors=[RotorState(index=j + 1, rpm=nan, power_w=inf) for j in range(12)],
        arms=[ArmState(index=i + 1, tilt_meas_rad=nan) for i in range(6)],
        battery=BatteryState(voltage_v=nan, remaining=inf),
        total_power_w=nan,
        mode="HOLD",
    )
    inp = scene_input_from_state(state)
    assert inp.position_m.tolist() == [0.0, 0.0, 0.0]
    assert inp.quat_wxyz.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert inp.rotor_rpm == [None] * 12 and inp.rotor_power_w == [None] * 12
    assert inp.tilt_meas_rad == [None] * 6
    count = scene.update_count
    scene.update(inp)  # raised ValueError (round(nan)) before the guard
    assert scene.update_count == count + 1
    assert scene.status_text["battery"] == "not reported"
    assert np.all(np.isfinite(np.asarray(scene._h["thrust"].points)))


def busy_input() -> SceneInput:
    return SceneInput(
        position_m=np.array([0.5, -0.2, 1.5]),
        mode="OFFBOARD",
        armed=True,
        link_state="connected",
        battery_voltage_v=24.1,
        battery_remaining=0.93,
        total_power_w=480.0,
    )


def test_scene_access_view_port_in_use_is_an_error_naming_the_port(scene: VehicleScene) -> None:
    """viser alone would quietly take the next port, and the app would embed the wrong one."""
    taken = VehicleScene(MODEL, "127.0.0.1", scene.port)
    with pytest.raises(OSError, match=f"127.0.0.1:{scene.port}.*viser_port"):
        taken.start()
    assert taken.server is None and taken.gate is None
