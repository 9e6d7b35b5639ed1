"""Acceptance: one `voliro-sim run` watched and commanded by two ground stations at once, as
PX4 SITL serves QGroundControl and others on separate MAVLink instances: a QGroundControl-like
pymavlink client listening on the GCS link's port (14550 by default) and the real voliro-gcs
(its app under uvicorn) listening on the second GCS link's port (14560 by default). Each gets
the vehicle's HEARTBEAT and telemetry, each command is answered on the link it came on, and each
ground station sees what the other commanded.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.gcs_server import AUTH, GcsServer, make_settings
from _support.ports import free_udp_port
from _support.sim_run import SimRun
from _support.waiting import wait_for
from pymavlink import mavutil
from voliro_core.mavlink.dialect import voliro as mavlink

START_TIMEOUT_S = 240.0  # the simulator compiles its flight code before its links open
WAIT_S = 30.0
QGC_SYSID, QGC_COMPID = 255, 190  # QGroundControl's own ids


@pytest.fixture
def two_stations(tmp_path: Path) -> Iterator[tuple[Any, GcsServer, SimRun]]:
    qgc_port, gcs2_port, api_port = free_udp_port(), free_udp_port(), free_udp_port()
    qgc = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{qgc_port}", source_system=QGC_SYSID, source_component=QGC_COMPID
    )
    gcs = GcsServer(make_settings(tmp_path / "gcs", gcs2_port)).start()
    sim = SimRun(qgc_port, api_port, gcs2_port).start()
    try:
        wait_for(
            lambda: qgc.recv_match(type="HEARTBEAT", blocking=True, timeout=0.5),
            START_TIMEOUT_S,
            "a HEARTBEAT at the QGroundControl port",
            check=sim.check_running,
            detail=sim.output,
        )
        gcs.wait_link("connected", timeout_s=WAIT_S)
        yield qgc, gcs, sim
    finally:
        sim.stop()
        gcs.stop()
        qgc.close()


def _qgc_message(qgc: Any, kind: str, **fields: Any) -> Any:
    def match() -> Any:
        m = qgc.recv_match(type=kind, blocking=True, timeout=0.5)
        return m if m is not None and all(getattr(m, k) == v for k, v in fields.items()) else None

    return wait_for(match, WAIT_S, f"{kind} {fields} at the QGroundControl port")


def _qgc_command(qgc: Any, command: int, *params: float) -> tuple[Any, set[str]]:
    """Send a COMMAND_LONG; its COMMAND_ACK, and the kinds of message that came before it."""
    qgc.mav.command_long_send(1, 1, command, 0, *params, *[0.0] * (7 - len(params)))
    seen: set[str] = set()

    def ack() -> Any:
        m = qgc.recv_match(blocking=True, timeout=0.5)
        if m is None:
            return None
        seen.add(m.get_type())
        return m if m.get_type() == "COMMAND_ACK" and m.command == command else None

    return wait_for(ack, WAIT_S, f"COMMAND_ACK of {command} at the QGroundControl port"), seen


def _armed(heartbeat: Any) -> bool:
    return bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def test_run_qgc_and_voliro_gcs_watch_and_command_one_vehicle(
    two_stations: tuple[Any, GcsServer, SimRun],
) -> None:
    qgc, gcs, sim = two_stations
    assert any("GCS2 link" in line for line in sim.stdout_lines), sim.output()
    # Telemetry on both links at once: QGC's streams, and voliro-gcs's state moving on.
    hb = _qgc_message(qgc, "HEARTBEAT")
    assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
    _qgc_message(qgc, "ATTITUDE")
    with gcs.client() as c:
        first_ms = c.get("/api/state").json()["boot_time_ms"]
        wait_for(
            lambda: c.get("/api/state").json()["boot_time_ms"] > first_ms,
            WAIT_S,
            "voliro-gcs's vehicle state advancing",
        )
        # QGroundControl's command, answered on its own link.
        version = mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
        ack, seen = _qgc_command(qgc, mavlink.MAV_CMD_REQUEST_MESSAGE, version)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        assert (ack.target_system, ack.target_component) == (QGC_SYSID, QGC_COMPID)
        assert "AUTOPILOT_VERSION" in seen

        # voliro-gcs arms over its link; QGroundControl sees the vehicle armed.
        # (retried: the vehicle's arming checks settle in its first seconds)
        wait_for(
            lambda: c.post("/api/commands/arm", headers=AUTH).status_code == 200,
            WAIT_S,
            "voliro-gcs arming the vehicle",
        )
        wait_for(
            lambda: _armed(_qgc_message(qgc, "HEARTBEAT")), WAIT_S, "QGC seeing the vehicle armed"
        )
        # QGroundControl disarms; voliro-gcs sees it.
        ack, _ = _qgc_command(qgc, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        wait_for(
            lambda: c.get("/api/state").json()["armed"] is False,
            WAIT_S,
            "voliro-gcs seeing the vehicle disarmed",
        )
