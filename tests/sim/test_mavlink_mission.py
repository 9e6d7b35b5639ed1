"""The mission protocol's edges with a pymavlink client, as PX4's mavlink_mission.cpp answers
them: a legacy float MISSION_ITEM upload (answered with MISSION_REQUEST once the client uses
the float form), too many items (NO_SPACE), an out-of-range download request (ERROR), a
set-current outside the mission (a STATUSTEXT, no change), the lost-request retry, and
MISSION_CURRENT's total for an empty mission.
"""

from __future__ import annotations

import math

import pytest
from mavlink_vehicle import Vehicle
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_sim.mavlink.mission import MAX_COUNT, RETRY_TIMEOUT_S

M = mavlink.MAV_MISSION_TYPE_MISSION
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def _legacy_item(v: Vehicle, seq: int, command: int, up_m: float) -> object:
    h = v.endpoint.config.home
    return v.gcs.mav.mission_item_encode(1, 1, seq, REL, command, 0, 1, 0, 0, 0, math.nan,
                                         h.lat_deg + 1e-5 * seq, h.lon_deg, up_m, M)


def test_mission_legacy_float_upload_is_stored_and_downloads_as_ints(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.mission_count_encode(1, 1, 2, M))
    req = c.wait_type("MISSION_REQUEST_INT", seq=0)  # PX4 asks in the INT form first
    assert req.mission_type == M
    c.send(_legacy_item(vehicle, 0, mavlink.MAV_CMD_NAV_TAKEOFF, 2.0))
    c.wait_type("MISSION_REQUEST", seq=1)  # then follows the client's float form
    c.send(_legacy_item(vehicle, 1, mavlink.MAV_CMD_NAV_WAYPOINT, 3.0))
    assert c.wait_type("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED
    items = vehicle.sim.fsw.nav.mission.items
    # 1e-5 deg north ~ 1.11 m, as float32 degrees carry it (~0.4 m steps: why MISSION_INT is)
    assert items[1].position_m[1] == pytest.approx(1.11, abs=0.5)
    assert items[1].position_m[2] == 3.0

    c.send(c.mav.mission_request_list_encode(1, 1, M))
    assert c.wait_type("MISSION_COUNT").count == 2
    c.send(c.mav.mission_request_int_encode(1, 1, 1 + 1, M))  # not the next one: refused
    assert c.wait_type("MISSION_ACK").type == mavlink.MAV_MISSION_ERROR
    c.send(c.mav.mission_request_list_encode(1, 1, M))
    c.wait_type("MISSION_COUNT")
    c.send(c.mav.mission_request_int_encode(1, 1, 0, M))
    it = c.wait_type("MISSION_ITEM_INT", seq=0)
    assert it.frame == mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and it.command == 22
    # The float32 latitude as received, in degE7.
    assert abs(it.x - vehicle.endpoint.config.home.lat_deg * 1e7) < 50


def test_mission_too_many_items_no_space_and_set_current_outside(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.mission_count_encode(1, 1, MAX_COUNT[M] + 1, M))
    assert c.wait_type("MISSION_ACK").type == mavlink.MAV_MISSION_NO_SPACE
    c.send(c.mav.mission_set_current_encode(1, 1, 3))
    c.wait(lambda m: m.get_type() == "STATUSTEXT" and "Not in list" in m.text)
    cur = c.wait_type("MISSION_CURRENT", timeout_s=5.0)
    assert cur.total == 0xFFFF and cur.mission_state == mavlink.MISSION_STATE_NO_MISSION


def test_mission_lost_request_is_repeated(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.mission_count_encode(1, 1, 1, M))
    c.wait_type("MISSION_REQUEST_INT", seq=0)
    # Not answered: PX4 asks again after its retry timeout.
    again = c.wait_type("MISSION_REQUEST_INT", seq=0, timeout_s=10 * RETRY_TIMEOUT_S)
    assert again.mission_type == M
    c.send(_legacy_item(vehicle, 0, mavlink.MAV_CMD_NAV_WAYPOINT, 2.0))
    assert c.wait_type("MISSION_ACK").type == mavlink.MAV_MISSION_ACCEPTED



def test_mission_bad_frame_and_command_get_px4_errors_and_keep_the_plan(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    h = vehicle.endpoint.config.home
    lat, lon = round(h.lat_deg * 1e7), round(h.lon_deg * 1e7)
    cases = [
        (mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT,
         mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_LOITER_TURNS,
         mavlink.MAV_MISSION_UNSUPPORTED),
        (mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_MISSION_UNSUPPORTED),
        (mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_RALLY_POINT,
         mavlink.MAV_MISSION_ERROR),  # a rally point in a mission
    ]
    for frame, command, error in cases:
        c.send(c.mav.mission_count_encode(1, 1, 1, M))
        c.wait_type("MISSION_REQUEST_INT", seq=0)
        c.send(c.mav.mission_item_int_encode(1, 1, 0, frame, command, 0, 1, 0, 0, 0, 0, lat,
                                             lon, 2.0, M))
        assert c.wait_type("MISSION_ACK").type == error, (frame, command)
    assert vehicle.sim.mission_progress().count == 0
