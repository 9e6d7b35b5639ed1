"""GET /api/link/components and the link's settings, through a real uvicorn and real UDP."""

from __future__ import annotations

import socket
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import GcsServer, make_settings
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from pydantic import ValidationError
from voliro_gcs.link.dialect import make_mav
from voliro_gcs.settings import Settings

MAV_TYPE_ONBOARD_CONTROLLER = 18
MAV_AUTOPILOT_INVALID = 8
PASSPHRASE = "api test passphrase"


def test_link_components_lists_the_vehicle_pinned_and_a_companion_not(
    tmp_path: Path, gcs_port: int, fake_vehicle: FakeVehicle
) -> None:
    gcs = GcsServer(make_settings(tmp_path, gcs_port, vehicle_system_id=1)).start()
    companion = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    companion.bind(("127.0.0.1", 0))
    mav = make_mav(None, 1, 191)
    try:
        gcs.wait_link("connected")
        hb = mav.heartbeat_encode(MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID, 0, 0, 4)
        companion.sendto(hb.pack(mav), ("127.0.0.1", gcs_port))
        with gcs.client() as c:

            def listed() -> dict[str, Any] | None:
                body: dict[str, Any] = c.get("/api/link/components").json()
                return body if len(body["components"]) == 2 else None

            body = wait_for(listed, 10.0, "the vehicle and the companion listed")
        by_id = {(x["system_id"], x["component_id"]): x for x in body["components"]}
        vehicle, other = by_id[(1, 1)], by_id[(1, 191)]
        assert vehicle["pinned"] and vehicle["autopilot"] == "PX4"
        assert vehicle["mav_type"] == "DODECAROTOR" and vehicle["messages"] > 0
        assert not other["pinned"] and other["mav_type"] == "ONBOARD_CONTROLLER"
        assert other["address"] == f"127.0.0.1:{companion.getsockname()[1]}"
        assert body["vehicle_system_id"] == 1 and body["signing"] is False
    finally:
        companion.close()
        gcs.stop()


def test_link_settings_validate_forward_system_id_and_key_and_never_show_the_key(
    tmp_path: Path,
) -> None:
    with pytest.raises(ValidationError, match="only udpout"):
        Settings(data_dir=tmp_path, forward=["udpin://0.0.0.0:14551"])
    with pytest.raises(ValidationError, match="vehicle_system_id"):
        Settings(data_dir=tmp_path, vehicle_system_id=0)
    with pytest.raises(ValidationError, match="signing key is empty") as err:
        Settings(data_dir=tmp_path, signing_key="   ")
    s = Settings(
        data_dir=tmp_path, forward=["udpout://127.0.0.1:14551"], signing_key=PASSPHRASE
    )
    assert s.signing_secret is not None and len(s.signing_secret) == 32
    for shown in (repr(s), str(s), s.model_dump_json(), str(err.value)):
        assert PASSPHRASE not in shown
