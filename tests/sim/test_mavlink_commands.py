"""The endpoint's commands over UDP: COMMAND_LONG / COMMAND_INT (versions, arming, take-off,
land, hold, PX4 custom modes, mission start), the legacy SET_MODE, unknown commands and wrong
targets.
"""

from __future__ import annotations

import math

import pytest
from mavlink_vehicle import Vehicle, take_off
from voliro_core.mavlink import px4
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_sim.flight import FlightMode


# --------------------------------------------------------------------- versions
def test_mavlink_autopilot_version_on_request_and_capabilities(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    av = c.wait_type("AUTOPILOT_VERSION")
    for cap in (
        mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2,
        mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT,
        mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT,
        mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE,
        mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET,
        mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED,
    ):
        assert av.capabilities & cap
    assert av.flight_sw_version >> 24 == 1  # the PX4 major version whose behaviour we follow


def test_mavlink_protocol_version_request_answers(vehicle: Vehicle) -> None:
    ack, _ = vehicle.gcs.command(mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    pv = vehicle.gcs.wait_type("PROTOCOL_VERSION")
    assert (pv.version, pv.min_version, pv.max_version) == (200, 100, 200)


# --------------------------------------------------------------------- commands
def test_mavlink_takeoff_land_hold_modes_in_heartbeat(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    ack, texts = c.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert ack.result == mavlink.MAV_RESULT_DENIED and texts  # not armed: refused with a reason
    take_off(vehicle, 1.0)
    ack, _ = c.command(mavlink.MAV_CMD_NAV_LOITER_UNLIM)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.wait(
        lambda m: m.get_type() == "HEARTBEAT" and px4.decode_custom_mode(m.custom_mode) == (4, 3)
    )
    ack, _ = c.command(mavlink.MAV_CMD_NAV_LAND)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.wait(
        lambda m: m.get_type() == "HEARTBEAT" and px4.decode_custom_mode(m.custom_mode) == (4, 6)
    )
    c.wait(
        lambda m: (
            m.get_type() == "EXTENDED_SYS_STATE"
            and m.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
        ),
        timeout_s=20.0,
    )


def test_mavlink_command_int_takeoff_relative_frame(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    c.drain()
    c.send(
        c.mav.command_int_encode(
            1,
            1,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_CMD_NAV_TAKEOFF,
            0,
            0,
            math.nan,
            0,
            0,
            math.nan,
            0,
            0,
            0.8,
        )
    )
    ack = c.wait_type("COMMAND_ACK", command=mavlink.MAV_CMD_NAV_TAKEOFF)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    # The take-off setpoint climbs at MPC_TKO_SPEED to 0.8 m above home, and stops there.
    pt = c.wait(lambda m: m.get_type() == "POSITION_TARGET_LOCAL_NED" and m.z < -0.79, 15.0)
    assert pt.z == pytest.approx(-0.8, abs=0.01)


def test_mavlink_arm_disarm_force_and_bad_param(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    ack, _ = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ack, _ = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.wait(
        lambda m: (
            m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        )
    )
    ack, texts = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.5)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert "param1" in "".join(texts)


def test_mavlink_unknown_command_unsupported(vehicle: Vehicle) -> None:
    ack, _ = vehicle.gcs.command(mavlink.MAV_CMD_DO_SET_SERVO, 1.0, 1500.0)
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_mavlink_wrong_target_system_is_ignored(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    c.send(
        c.mav.command_long_encode(
            42, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
    )
    c.send(
        c.mav.command_long_encode(
            1, 99, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0
        )
    )
    c.send(c.mav.param_set_encode(42, 1, b"VX_KP", 30.0, mavlink.MAV_PARAM_TYPE_REAL32))
    assert not any(m.get_type() in ("COMMAND_ACK", "PARAM_VALUE") for m in c.messages(1.0))
    assert not vehicle.sim.snapshot().armed
    assert vehicle.sim.params.get("VX_KP") != 30.0


def test_mavlink_set_mode_unavailable_and_playback(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    custom = float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    ack, texts = c.command(mavlink.MAV_CMD_DO_SET_MODE, custom, px4.MainMode.POSCTL, 0)
    assert ack.result == mavlink.MAV_RESULT_DENIED and "POSCTL" in "".join(texts)
    ack, texts = c.command(mavlink.MAV_CMD_DO_SET_MODE, 0.0, 4, 3)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    take_off(vehicle, 1.5)
    ack, texts = c.command(
        mavlink.MAV_CMD_DO_SET_MODE, custom, px4.MainMode.AUTO, px4.AutoSubMode.MISSION
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    c.wait(
        lambda m: m.get_type() == "HEARTBEAT" and px4.decode_custom_mode(m.custom_mode) == (4, 11)
    )
    assert vehicle.sim.snapshot().mode == FlightMode.PLAYBACK
    # Back to hold, then MISSION_START plays the built-in again.
    ack, _ = c.command(mavlink.MAV_CMD_NAV_LOITER_UNLIM)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ack, texts = c.command(mavlink.MAV_CMD_MISSION_START, 0.0, 0.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    assert vehicle.sim.snapshot().mode == FlightMode.PLAYBACK


def test_mavlink_legacy_set_mode_message_switches(vehicle: Vehicle) -> None:
    take_off(vehicle, 1.0)
    c = vehicle.gcs
    c.send(
        c.mav.set_mode_encode(
            1,
            mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
            px4.encode_custom_mode(px4.MainMode.AUTO, px4.AutoSubMode.LAND),
        )
    )
    c.wait(
        lambda m: m.get_type() == "HEARTBEAT" and px4.decode_custom_mode(m.custom_mode) == (4, 6)
    )
