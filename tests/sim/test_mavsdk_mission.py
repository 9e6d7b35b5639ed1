"""Acceptance: MAVSDK (PyPI ``mavsdk``, the native v4 API) against the simulator's mission
protocol, mission execution, go-to, return and geofence, as it uses them with PX4: mission_raw
upload / download / clear of missions, fences and rally points, a flown mission whose items are
reached (MISSION_ITEM_REACHED, read by pymavlink on the ground-station link), PX4's MISSION_ACK
errors for bad items while the vehicle keeps flying, action goto_location / land /
return_to_launch, and a geofence breach that returns to the closest rally point.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from _support.mavsdk_sim import RunningSim, running_sim
from _support.waiting import wait_for
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_sim.flight import FlightMode

mavsdk = pytest.importorskip("mavsdk")
from mavsdk import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.plugins.action.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw.mission_raw import (  # noqa: E402
    MissionItem,
    MissionRaw,
    MissionRawError,
    MissionRawResult,
)
from mavsdk.plugins.param.param import Param  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import FlightMode as MavsdkMode  # noqa: E402
from mavsdk.plugins.telemetry.telemetry import Telemetry  # noqa: E402

SPEED = 3.0
FLIGHT_S = 90.0  # wall-time budget of one automatic flight phase
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
MISSION, FENCE, RALLY = (mavlink.MAV_MISSION_TYPE_MISSION, mavlink.MAV_MISSION_TYPE_FENCE,
                         mavlink.MAV_MISSION_TYPE_RALLY)


@pytest.fixture
def vehicle(tmp_path: Path) -> Iterator[tuple[RunningSim, Any]]:
    with running_sim(tmp_path, SPEED) as rs:
        drone = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            drone.add_any_connection(f"udpin://127.0.0.1:{rs.api_port}")
            system = drone.first_autopilot(10.0)
            assert system is not None, "MAVSDK found no autopilot"
            yield rs, system
        finally:
            drone.destroy()


def _item(rs: RunningSim, seq: int, command: int, east_m: float, north_m: float, up_m: float,
          p: tuple[float, float, float, float] = (0.0, 0.0, 0.0, math.nan),
          mission_type: int = MISSION, frame: int = REL) -> MissionItem:
    lat, lon, _ = rs.global_of(east_m, north_m, up_m)
    return MissionItem(seq, frame, command, int(seq == 0), 1, *p, round(lat * 1e7),
                       round(lon * 1e7), up_m, mission_type)


def _fields(it: MissionItem) -> tuple[Any, ...]:
    return (it.seq, it.frame, it.command, it.x, it.y, it.z, it.mission_type)


# A pymavlink client in its own process (parsing a whole telemetry link in Python would take
# the simulator's thread's GIL): prints each MISSION_ITEM_REACHED and MISSION_CURRENT seq.
_LISTENER = """
import socket, sys
from pymavlink import mavutil
c = mavutil.mavlink_connection(sys.argv[1], source_system=254)
# A deep buffer: a busy machine must not drop the one MISSION_ITEM_REACHED of an item.
c.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 23)
print("ready", flush=True)
while True:
    m = c.recv_match(type=["MISSION_ITEM_REACHED", "MISSION_CURRENT"], blocking=True)
    print("R" if m.get_type() == "MISSION_ITEM_REACHED" else "C", m.seq, flush=True)
"""


class _ReachedListener:
    """MISSION_ITEM_REACHED and MISSION_CURRENT seen on the ground-station link (pymavlink)."""

    def __init__(self, port: int) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", _LISTENER, f"udpin:127.0.0.1:{port}"],
            stdout=subprocess.PIPE, text=True)
        assert self.proc.stdout is not None
        assert self.proc.stdout.readline().strip() == "ready"
        self.reached: set[int] = set()
        self.current: list[int] = []
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            kind, seq = line.split()
            if kind == "R":
                self.reached.add(int(seq))
            elif not self.current or self.current[-1] != int(seq):
                self.current.append(int(seq))

    def close(self) -> None:
        self.proc.kill()
        self.proc.wait(5.0)
        self._thread.join(2.0)


@pytest.mark.timeout(120)
def test_mavsdk_mission_fence_rally_upload_download_clear(
    vehicle: tuple[RunningSim, Any],
) -> None:
    rs, system = vehicle
    mission = MissionRaw(system)
    # MAVSDK downloads only from an autopilot whose AUTOPILOT_VERSION has MISSION_INT (else
    # INT_MESSAGES_NOT_SUPPORTED): every download below proves the capability bits.
    items = [
        _item(rs, 0, mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 2.0),
        _item(rs, 1, mavlink.MAV_CMD_NAV_WAYPOINT, 2.0, 1.0, 2.5, (1.0, 0.5, 0.0, 90.0)),
        _item(rs, 2, mavlink.MAV_CMD_WAYPOINT_USER_1, 2.0, 1.0, 2.5, (0.0, 10.0, -5.0, 90.0)),
        _item(rs, 3, mavlink.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0),
    ]
    mission.upload_mission(items)
    assert rs.sim.mission_progress().count == 4
    down = mission.download_mission()
    assert [_fields(d) for d in down] == [_fields(i) for i in items]
    assert [d.param2 for d in down] == [0.0, 0.5, 10.0, 0.0]
    mission.set_current_mission_item(2)
    wait_for(lambda: rs.sim.mission_progress().current == 2, 5.0, "current item 2")

    # A fence: an inclusion polygon (4 vertices) and an exclusion circle; two rally points.
    square = [(-10.0, -10.0), (10.0, -10.0), (10.0, 10.0), (-10.0, 10.0)]
    fence = [_item(rs, i, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, e, n, 0.0,
                   (4.0, 0.0, 0.0, 0.0), FENCE) for i, (e, n) in enumerate(square)]
    fence.append(_item(rs, 4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 5.0, 5.0, 0.0,
                       (2.0, 0.0, 0.0, 0.0), FENCE))
    mission.upload_geofence(fence)
    loaded = rs.sim.fsw.auto.fence
    assert len(loaded.inclusion_polygons) == 1 and len(loaded.exclusion_circles) == 1
    assert loaded.inclusion_polygons[0][1] == pytest.approx([10.0, -10.0], abs=0.01)
    assert [_fields(d) for d in mission.download_geofence()] == [_fields(f) for f in fence]
    rally = [_item(rs, i, mavlink.MAV_CMD_NAV_RALLY_POINT, e, n, 3.0, mission_type=RALLY)
             for i, (e, n) in enumerate([(4.0, 2.0), (-3.0, 0.0)])]
    mission.upload_rally_points(rally)
    assert [p[:2].round(2).tolist() for p in rs.sim.fsw.nav.rally_points_m] == [
        [4.0, 2.0], [-3.0, 0.0]]
    assert [_fields(d) for d in mission.download_rallypoints()] == [_fields(r) for r in rally]

    # Errors as PX4: an unsupported command, an unsupported frame; the mission stays.
    bad_cmd = [_item(rs, 0, mavlink.MAV_CMD_NAV_LOITER_TURNS, 1.0, 1.0, 2.0)]
    with pytest.raises(MissionRawError) as err:
        mission.upload_mission(bad_cmd)
    assert err.value.result == MissionRawResult.UNSUPPORTED
    bad_frame = [_item(rs, 0, mavlink.MAV_CMD_NAV_WAYPOINT, 1.0, 1.0, 2.0,
                       frame=mavlink.MAV_FRAME_LOCAL_NED)]
    with pytest.raises(MissionRawError) as err:
        mission.upload_mission(bad_frame)
    assert err.value.result != MissionRawResult.SUCCESS
    assert rs.sim.mission_progress().count == 4

    # Clear: an empty mission.
    mission.clear_mission()
    assert rs.sim.mission_progress().count == 0
    try:
        assert mission.download_mission() == []
    except MissionRawError as exc:
        assert exc.result == MissionRawResult.NO_MISSION_AVAILABLE


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_mavsdk_mission_flown_reaches_every_item_and_lands(
    vehicle: tuple[RunningSim, Any],
) -> None:
    rs, system = vehicle
    mission, action, telemetry = MissionRaw(system), Action(system), Telemetry(system)
    listener = _ReachedListener(rs.gcs_port)
    try:
        items = [
            _item(rs, 0, mavlink.MAV_CMD_NAV_TAKEOFF, 0.0, 0.0, 2.0),
            _item(rs, 1, mavlink.MAV_CMD_DO_CHANGE_SPEED, 0.0, 0.0, 0.0, (1.0, 3.0, -1.0, 0.0)),
            _item(rs, 2, mavlink.MAV_CMD_NAV_WAYPOINT, 3.0, 2.0, 2.5, (1.0, 0.5, 0.0, 0.0)),
            # 6-DOF waypoint: roll 10 deg, pitch -8 deg, heading 90 deg (east).
            _item(rs, 3, mavlink.MAV_CMD_WAYPOINT_USER_1, 3.0, 2.0, 2.5, (1.0, 10.0, -8.0, 90.0)),
            _item(rs, 4, mavlink.MAV_CMD_NAV_LAND, 0.0, 0.0, 0.0),
        ]
        for i in (1,):  # DO_CHANGE_SPEED has no position: MAV_FRAME_MISSION
            items[i].frame, items[i].x, items[i].y = mavlink.MAV_FRAME_MISSION, 0, 0
        mission.upload_mission(items)
        action.arm()
        mission.start_mission()
        wait_for(lambda: rs.sim.mode == FlightMode.MISSION, 10.0, "AUTO.MISSION")
        wait_for(lambda: rs.sim.mission_progress().current >= 3, FLIGHT_S, "waypoint 2")

        # At the 6-DOF waypoint: the attitude held there is the item's.
        def _at_6dof() -> bool:
            e = telemetry.attitude_euler()
            return (rs.sim.mission_progress().current == 3 and abs(e.roll_deg - 10.0) < 1.0
                    and abs(e.pitch_deg + 8.0) < 1.0 and abs(e.yaw_deg - 90.0) < 1.5)

        wait_for(_at_6dof, FLIGHT_S, "the 6-DOF waypoint's attitude")

        # A bad upload in flight: refused with PX4's error, the vehicle flies on.
        with pytest.raises(MissionRawError) as err:
            mission.upload_mission([_item(rs, 0, mavlink.MAV_CMD_NAV_LOITER_TURNS, 0, 0, 2.0)])
        assert err.value.result == MissionRawResult.UNSUPPORTED
        assert rs.sim.armed and rs.sim.mission_progress().count == 5

        wait_for(lambda: not rs.sim.armed, FLIGHT_S, "landed and disarmed by the land item")
        pos = rs.sim.estimate.position_m
        assert math.hypot(pos[0], pos[1]) < 0.3  # the land item's spot: home
        wait_for(lambda: listener.reached >= {0, 1, 2, 3, 4}, 10.0,
                 "MISSION_ITEM_REACHED for every item",
                 detail=lambda: f"reached {sorted(listener.reached)}")
        assert listener.current[:1] == [0] and 4 in listener.current
        assert mission.mission_progress().current >= 4
    finally:
        listener.close()


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_mavsdk_goto_land_then_return_to_launch(vehicle: tuple[RunningSim, Any]) -> None:
    rs, system = vehicle
    action, telemetry, param = Action(system), Telemetry(system), Param(system)
    param.set_param_float("RTL_RETURN_ALT", 3.0)
    param.set_param_float("RTL_DESCEND_ALT", 2.0)
    action.arm()
    action.takeoff()
    wait_for(lambda: rs.sim.estimate.position_m[2] > 1.4, FLIGHT_S, "take-off")

    lat, lon, alt = rs.global_of(3.0, -2.0, 2.0)
    action.goto_location(lat, lon, alt, 45.0)
    wait_for(lambda: telemetry.flight_mode() == MavsdkMode.HOLD, 10.0, "HOLD (AUTO.LOITER)")

    def _at(east: float, north: float, up: float, tol_m: float = 0.1) -> bool:
        p = rs.sim.estimate.position_m
        return abs(p[0] - east) < tol_m and abs(p[1] - north) < tol_m and abs(p[2] - up) < tol_m

    # At rest there (the leg's last centimetres are slow): then landing lands on the spot.
    wait_for(lambda: _at(3.0, -2.0, 2.0, 0.02), FLIGHT_S, "the go-to point")
    assert telemetry.attitude_euler().yaw_deg == pytest.approx(45.0, abs=2.0)
    action.land()
    wait_for(lambda: not rs.sim.armed, FLIGHT_S, "landed at the go-to point")
    assert _at(3.0, -2.0, 0.0), rs.sim.estimate.position_m

    action.arm()
    action.takeoff()
    wait_for(lambda: rs.sim.estimate.position_m[2] > 1.4, FLIGHT_S, "second take-off")
    action.return_to_launch()
    wait_for(lambda: telemetry.flight_mode() == MavsdkMode.RETURN_TO_LAUNCH, 10.0, "AUTO.RTL")
    wait_for(lambda: rs.sim.estimate.position_m[2] > 2.9, FLIGHT_S, "climb to RTL_RETURN_ALT")
    wait_for(lambda: not rs.sim.armed, FLIGHT_S, "returned, landed and disarmed")
    assert _at(0.0, 0.0, 0.0), rs.sim.estimate.position_m


@pytest.mark.slow
@pytest.mark.timeout(240)
def test_mavsdk_geofence_breach_returns_to_closest_rally_point(
    vehicle: tuple[RunningSim, Any],
) -> None:
    rs, system = vehicle
    action, mission, param = Action(system), MissionRaw(system), Param(system)
    for name, value in (("RTL_RETURN_ALT", 2.0), ("RTL_DESCEND_ALT", 2.0)):
        param.set_param_float(name, value)
    param.set_param_int("GF_ACTION", 3)  # return
    mission.upload_geofence([_item(rs, 0, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0, 0.0,
                                   0.0, (5.0, 0.0, 0.0, 0.0), FENCE)])
    mission.upload_rally_points([_item(rs, 0, mavlink.MAV_CMD_NAV_RALLY_POINT, 4.0, 2.0, 2.0,
                                       mission_type=RALLY)])
    action.arm()
    action.takeoff()
    wait_for(lambda: rs.sim.estimate.position_m[2] > 1.4, FLIGHT_S, "take-off")
    lat, lon, alt = rs.global_of(9.0, 0.0, 2.0)
    action.goto_location(lat, lon, alt, math.nan)
    wait_for(lambda: rs.sim.mode == FlightMode.RTL, FLIGHT_S, "the breach's return")
    assert rs.sim.estimate.position_m[0] < 6.0  # caught at the fence, not at the target
    wait_for(lambda: not rs.sim.armed, FLIGHT_S, "landed at the rally point")
    p = rs.sim.estimate.position_m
    assert p[0] == pytest.approx(4.0, abs=0.15) and p[1] == pytest.approx(2.0, abs=0.15)
