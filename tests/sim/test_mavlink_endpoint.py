"""The PX4-like MAVLink endpoint over real UDP sockets, with pymavlink as the client.

The simulator runs in-process: a Runner thread at a speed factor with the endpoint as its
on_tick hook, both links bound to free ports on 127.0.0.1. Every message of docs/mavlink.md is
exercised, and each bad-input case (garbage, bad CRC, unknown ids, wrong targets, NaN and
out-of-range setpoints and parameters).
"""

from __future__ import annotations

import math
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pyulog import ULog
from voliro_core.mavlink import px4
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_sim.flight import FlightMode, Runner, Simulator
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint

SPEED = 4.0  # simulated seconds per wall second
WAIT_S = 3.0  # wall-time budget for one expected answer
GCS_SYSID, GCS_COMPID = 255, 190


class Client:
    """A MAVLink client on its own UDP socket (like QGroundControl or a script)."""

    def __init__(self, sock: socket.socket, vehicle: tuple[str, int]) -> None:
        self.sock = sock
        self.vehicle = vehicle
        self.mav = mavlink.MAVLink(None, srcSystem=GCS_SYSID, srcComponent=GCS_COMPID)
        self.mav.robust_parsing = True
        self.seen: list[Any] = []  # messages that arrived before the last COMMAND_ACK

    def send(self, msg: Any) -> None:
        self.sock.sendto(msg.pack(self.mav), self.vehicle)
        self.mav.seq = (self.mav.seq + 1) % 256

    def send_raw(self, data: bytes) -> None:
        self.sock.sendto(data, self.vehicle)

    def messages(self, timeout_s: float) -> Iterator[Any]:
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            self.sock.settimeout(max(left, 0.001))
            try:
                data, _ = self.sock.recvfrom(65535)
            except TimeoutError:
                return
            except OSError:
                continue
            for m in self.mav.parse_buffer(data) or []:
                if m.get_type() != "BAD_DATA":
                    yield m

    def wait(self, pred: Callable[[Any], bool], timeout_s: float = WAIT_S) -> Any:
        """The first matching message, including those that came before the last ACK."""
        pending, self.seen = self.seen, []
        for i, m in enumerate(pending):
            if pred(m):
                self.seen = pending[i + 1 :]  # older messages are consumed with it
                return m
        for m in self.messages(timeout_s):
            if pred(m):
                return m
        raise AssertionError("expected message did not arrive")

    def wait_type(self, kind: str, timeout_s: float = WAIT_S, **fields: Any) -> Any:
        return self.wait(
            lambda m: m.get_type() == kind and all(getattr(m, k) == v for k, v in fields.items()),
            timeout_s,
        )

    def drain(self) -> None:
        self.seen = []
        for _ in self.messages(0.05):
            pass

    def command(
        self, command: int, *params: float, target: tuple[int, int] = (1, 1)
    ) -> tuple[Any, list[str]]:
        """COMMAND_LONG; returns the ACK and the STATUSTEXTs seen before it."""
        p = [*params] + [0.0] * (7 - len(params))
        self.drain()
        self.send(self.mav.command_long_encode(target[0], target[1], command, 0, *p))
        texts: list[str] = []
        self.seen = []
        for m in self.messages(WAIT_S):
            self.seen.append(m)
            if m.get_type() == "STATUSTEXT":
                texts.append(m.text)
            if m.get_type() == "COMMAND_ACK" and m.command == command:
                return m, texts
        raise AssertionError(f"no COMMAND_ACK for command {command}")

    def statustexts(self, timeout_s: float) -> str:
        """The STATUSTEXTs that arrive, concatenated (long texts come in 50-char chunks)."""
        return "".join(m.text for m in self.messages(timeout_s) if m.get_type() == "STATUSTEXT")


@dataclass
class Vehicle:
    sim: Simulator
    endpoint: MavlinkEndpoint
    gcs: Client  # where the vehicle sends GCS telemetry
    api: Client  # where the vehicle sends API telemetry
    log_dir: Path


def _udp_socket() -> socket.socket:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


@pytest.fixture
def vehicle(tmp_path: Path) -> Iterator[Vehicle]:
    gcs_sock, api_sock = _udp_socket(), _udp_socket()
    sim = Simulator(VehicleModel.default(), seed=11)
    config = EndpointConfig(
        gcs_port=gcs_sock.getsockname()[1],
        api_port=api_sock.getsockname()[1],
        gcs_bind_port=0,
        api_bind_port=0,
        log_dir=tmp_path / "logs",
    )
    endpoint = MavlinkEndpoint(sim, config)
    endpoint.start()
    runner = Runner(sim, speed=SPEED, on_tick=endpoint.on_tick)
    errors: list[BaseException] = []

    def _run() -> None:
        try:
            runner.run()
        except BaseException as exc:  # surfaced by the fixture's teardown
            errors.append(exc)

    thread = threading.Thread(target=_run, daemon=True)
    thread.start()
    try:
        yield Vehicle(
            sim,
            endpoint,
            Client(gcs_sock, endpoint.gcs_address),
            Client(api_sock, endpoint.api_address),
            tmp_path / "logs",
        )
    finally:
        runner.stop()
        thread.join(10.0)
        endpoint.stop()
        gcs_sock.close()
        api_sock.close()
    assert not errors, f"simulation loop died: {errors[0]!r}"
    assert not thread.is_alive()


def _take_off(v: Vehicle, altitude_m: float = 1.0) -> None:
    ack, texts = v.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    ack, texts = v.gcs.command(
        mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 6, v.endpoint.config.home.alt_amsl_m + altitude_m
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    v.gcs.wait(
        lambda m: m.get_type() == "LOCAL_POSITION_NED" and m.z < -0.95 * altitude_m, timeout_s=15.0
    )


# --------------------------------------------------------------------- identity
def test_mavlink_heartbeat_identifies_as_px4_dodecarotor(vehicle: Vehicle) -> None:
    for client in (vehicle.gcs, vehicle.api):
        hb = client.wait_type("HEARTBEAT")
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1
        assert hb.type == mavlink.MAV_TYPE_DODECAROTOR
        assert hb.autopilot == mavlink.MAV_AUTOPILOT_PX4
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        assert px4.decode_custom_mode(hb.custom_mode) == (4, 3)  # AUTO.LOITER while idle
        assert hb.system_status == mavlink.MAV_STATE_STANDBY
        assert hb.get_header().mlen > 0 and hb.get_msgbuf()[0] == 0xFD  # MAVLink 2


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


# --------------------------------------------------------------------- telemetry
def test_mavlink_default_streams_all_arrive_with_sane_content(vehicle: Vehicle) -> None:
    want = {
        "HEARTBEAT",
        "SYS_STATUS",
        "EXTENDED_SYS_STATE",
        "BATTERY_STATUS",
        "SYSTEM_TIME",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "LOCAL_POSITION_NED",
        "ODOMETRY",
        "GLOBAL_POSITION_INT",
        "HOME_POSITION",
        "ESC_STATUS",
        "ESC_INFO",
        "ACTUATOR_OUTPUT_STATUS",
        "DEBUG_FLOAT_ARRAY",
    }
    seen: dict[str, list[Any]] = {}
    for m in vehicle.api.messages(6.0):
        seen.setdefault(m.get_type(), []).append(m)
        if (
            want <= set(seen)
            and len(seen["ESC_STATUS"]) >= 3
            and len(seen["ESC_INFO"]) >= 3
            and {m.name for m in seen["DEBUG_FLOAT_ARRAY"]} == {"TILT", "WRENCH"}
        ):
            break
    assert want <= set(seen), f"missing {want - set(seen)}"
    model = vehicle.sim.model
    home = vehicle.endpoint.config.home
    assert {m.index for m in seen["ESC_STATUS"]} == {0, 4, 8}
    assert {m.index for m in seen["ESC_INFO"]} == {0, 4, 8}
    assert all(m.count == 12 for m in seen["ESC_INFO"])
    esc = seen["ESC_STATUS"][-1]
    assert all(
        v == pytest.approx(vehicle.sim.snapshot().battery_voltage_v, rel=0.05) for v in esc.voltage
    )
    aos = seen["ACTUATOR_OUTPUT_STATUS"][-1]
    assert aos.active == 18
    assert all(-1.0 <= a <= 1.0 for a in aos.actuator[12:18])
    names = {m.name for m in seen["DEBUG_FLOAT_ARRAY"]}
    assert names == {"TILT", "WRENCH"}
    tilt = next(m for m in seen["DEBUG_FLOAT_ARRAY"] if m.name == "TILT")
    assert tilt.array_id == 1 and len(tilt.data) == 58
    wrench = next(m for m in seen["DEBUG_FLOAT_ARRAY"] if m.name == "WRENCH")
    assert wrench.array_id == 2
    gp = seen["GLOBAL_POSITION_INT"][-1]
    assert gp.lat == pytest.approx(home.lat_deg * 1e7, abs=100)
    assert gp.lon == pytest.approx(home.lon_deg * 1e7, abs=100)
    assert gp.alt == pytest.approx(home.alt_amsl_m * 1000, abs=50)
    hp = seen["HOME_POSITION"][-1]
    assert (hp.latitude, hp.longitude) == (round(home.lat_deg * 1e7), round(home.lon_deg * 1e7))
    ess = seen["EXTENDED_SYS_STATE"][-1]
    assert ess.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND
    bat = seen["BATTERY_STATUS"][-1]
    cells = model.params.battery.cells_series
    assert sum(1 for v in bat.voltages if v != 65535) == cells
    assert bat.battery_remaining == 100
    att = seen["ATTITUDE"][-1]
    assert att.yaw == pytest.approx(math.pi / 2, abs=0.05)  # body x east = heading 90 deg
    q = seen["ATTITUDE_QUATERNION"][-1]
    assert math.hypot(q.q1, q.q2, q.q3, q.q4) == pytest.approx(1.0, abs=1e-5)
    od = seen["ODOMETRY"][-1]
    assert od.frame_id == mavlink.MAV_FRAME_LOCAL_NED
    assert od.child_frame_id == mavlink.MAV_FRAME_BODY_FRD
    ss = seen["SYS_STATUS"][-1]
    assert ss.voltage_battery == pytest.approx(
        vehicle.sim.snapshot().battery_voltage_v * 1000, rel=0.05
    )


def test_mavlink_flight_telemetry_targets_and_wrench_frd(vehicle: Vehicle) -> None:
    _take_off(vehicle, 1.0)
    c = vehicle.gcs
    pt = c.wait_type("POSITION_TARGET_LOCAL_NED")
    assert pt.coordinate_frame == mavlink.MAV_FRAME_LOCAL_NED
    assert pt.z == pytest.approx(-1.0, abs=0.05)
    at = c.wait_type("ATTITUDE_TARGET")
    assert math.hypot(*at.q) == pytest.approx(1.0, abs=1e-5)
    assert 0.0 < at.thrust < 1.0
    wrench = c.wait(lambda m: m.get_type() == "DEBUG_FLOAT_ARRAY" and m.name == "WRENCH")
    weight_n = vehicle.sim.model.weight_n
    # Hovering level: the desired force is the weight along body -z in FRD (up in FLU).
    assert wrench.data[2] == pytest.approx(-weight_n, rel=0.15)
    assert wrench.data[8] == pytest.approx(-weight_n, rel=0.15)
    ess = c.wait(
        lambda m: (
            m.get_type() == "EXTENDED_SYS_STATE"
            and m.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
        )
    )
    assert ess is not None
    hb = c.wait_type("HEARTBEAT")
    assert hb.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
    assert hb.system_status == mavlink.MAV_STATE_ACTIVE
    esc = c.wait_type("ESC_STATUS", index=0)
    assert all(r > 1000 for r in esc.rpm)
    aos = c.wait_type("ACTUATOR_OUTPUT_STATUS")
    assert all(0.0 < a < 1.0 for a in aos.actuator[0:12])


def test_mavlink_set_message_interval_disable_and_restore(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    att_id = mavlink.MAVLINK_MSG_ID_ATTITUDE
    ack, _ = c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att_id, -1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.drain()
    assert not any(m.get_type() == "ATTITUDE" for m in c.messages(1.0))
    # Only this link changed: the API link still streams ATTITUDE.
    vehicle.api.wait_type("ATTITUDE")
    c.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att_id)
    mi = c.wait_type("MESSAGE_INTERVAL", message_id=att_id)
    assert mi.interval_us == -1
    ack, _ = c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, att_id, 100_000.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.wait_type("ATTITUDE")
    c.command(mavlink.MAV_CMD_GET_MESSAGE_INTERVAL, att_id)
    assert c.wait_type("MESSAGE_INTERVAL", message_id=att_id).interval_us == 100_000
    ack, texts = c.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 12345.0, 1000.0)
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert "not streamed" in "".join(texts)


def test_mavlink_request_message_sends_one_stream_message(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_HOME_POSITION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, 397.0)  # COMPONENT_METADATA: none
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED


def test_mavlink_statustext_from_simulator_reaches_both_links(vehicle: Vehicle) -> None:
    vehicle.gcs.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert vehicle.api.wait(lambda m: m.get_type() == "STATUSTEXT" and "Armed" in m.text)


def test_mavlink_timesync_reply_echoes_ts1(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.timesync_encode(0, 123_456_789))
    reply = c.wait_type("TIMESYNC", ts1=123_456_789)
    assert reply.tc1 > 0


def test_mavlink_mission_request_list_answers_empty(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.mission_request_list_encode(1, 1, mavlink.MAV_MISSION_TYPE_MISSION))
    assert c.wait_type("MISSION_COUNT").count == 0


# --------------------------------------------------------------------- commands
def test_mavlink_takeoff_land_hold_modes_in_heartbeat(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    ack, texts = c.command(mavlink.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7)
    assert ack.result == mavlink.MAV_RESULT_DENIED and texts  # not armed: refused with a reason
    _take_off(vehicle, 1.0)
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
    _take_off(vehicle, 1.5)
    ack, texts = c.command(
        mavlink.MAV_CMD_DO_SET_MODE, custom, px4.MainMode.AUTO, px4.AutoSubMode.MISSION
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    c.wait(
        lambda m: m.get_type() == "HEARTBEAT" and px4.decode_custom_mode(m.custom_mode) == (4, 4)
    )
    assert vehicle.sim.snapshot().mode == FlightMode.PLAYBACK
    # Back to hold, then MISSION_START plays the built-in again.
    ack, _ = c.command(mavlink.MAV_CMD_NAV_LOITER_UNLIM)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    ack, texts = c.command(mavlink.MAV_CMD_MISSION_START, 0.0, 0.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    assert vehicle.sim.snapshot().mode == FlightMode.PLAYBACK


def test_mavlink_legacy_set_mode_message_switches(vehicle: Vehicle) -> None:
    _take_off(vehicle, 1.0)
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


# --------------------------------------------------------------------- parameters
def _param_value(c: Client, name: str) -> Any:
    return c.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)


def _as_int(value: float) -> int:
    result: int = struct.unpack("<i", struct.pack("<f", value))[0]
    return result


def test_mavlink_param_list_read_by_name_and_index(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    names = vehicle.sim.params.names()
    c.send(c.mav.param_request_list_encode(1, 1))
    got: dict[str, Any] = {}
    for m in c.messages(8.0):
        if m.get_type() == "PARAM_VALUE":
            got[m.param_id] = m
            if len(got) == len(names):
                break
    assert set(got) == set(names)
    assert {m.param_count for m in got.values()} == {len(names)}
    assert sorted(m.param_index for m in got.values()) == list(range(len(names)))
    assert got["VX_KP"].param_type == mavlink.MAV_PARAM_TYPE_REAL32
    assert got["VX_KP"].param_value == pytest.approx(vehicle.sim.params.get("VX_KP"))
    assert got["VX_TRAJ"].param_type == mavlink.MAV_PARAM_TYPE_INT32
    assert _as_int(got["VX_TRAJ"].param_value) == vehicle.sim.params.get("VX_TRAJ")
    c.send(c.mav.param_request_read_encode(1, 1, b"COM_OF_LOSS_T", -1))
    assert _param_value(c, "COM_OF_LOSS_T").param_value == pytest.approx(
        vehicle.sim.params.get("COM_OF_LOSS_T")
    )
    index = names.index("VX_TILT_RATE")
    c.send(c.mav.param_request_read_encode(1, 1, b"", index))
    assert _param_value(c, "VX_TILT_RATE").param_index == index


def test_mavlink_param_set_float_and_int32_bytewise_echo(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.send(c.mav.param_set_encode(1, 1, b"VX_KP", 30.5, mavlink.MAV_PARAM_TYPE_REAL32))
    assert _param_value(c, "VX_KP").param_value == pytest.approx(30.5)
    assert vehicle.sim.params.get("VX_KP") == pytest.approx(30.5)
    encoded = struct.unpack("<f", struct.pack("<i", 4))[0]
    c.send(c.mav.param_set_encode(1, 1, b"VX_TRAJ", encoded, mavlink.MAV_PARAM_TYPE_INT32))
    assert _as_int(_param_value(c, "VX_TRAJ").param_value) == 4
    assert vehicle.sim.params.get("VX_TRAJ") == 4
    # The echo also goes to the other link (PX4 broadcasts PARAM_VALUE).
    assert _as_int(_param_value(vehicle.api, "VX_TRAJ").param_value) == 4


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("VX_KP", math.nan, "finite"),
        ("VX_KP", -5.0, "range"),
        ("VX_TILT_RATE", 1e9, "range"),
        ("CA_SV_TL0_MINA", 0.0, "read-only"),
    ],
)
def test_mavlink_param_set_refused_keeps_value_and_says_why(
    vehicle: Vehicle, name: str, value: float, reason: str
) -> None:
    c = vehicle.gcs
    before = vehicle.sim.params.get(name)
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32))
    texts: list[str] = []
    echo = None
    for m in c.messages(WAIT_S):
        if m.get_type() == "STATUSTEXT":
            texts.append(m.text)
        if m.get_type() == "PARAM_VALUE" and m.param_id == name:
            echo = m
            break
    assert echo is not None and echo.param_value == pytest.approx(before)
    assert vehicle.sim.params.get(name) == before
    assert reason in "".join(texts), texts


def test_mavlink_param_set_unknown_name_statustext_only(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    c.send(c.mav.param_set_encode(1, 1, b"NO_SUCH_PARAM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32))
    msgs = list(c.messages(1.0))
    assert any(m.get_type() == "STATUSTEXT" and "NO_SUCH_PARAM" in m.text for m in msgs)
    assert not any(m.get_type() == "PARAM_VALUE" for m in msgs)


# --------------------------------------------------------------------- offboard
_POS_ONLY = (
    mavlink.POSITION_TARGET_TYPEMASK_VX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_VZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AX_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AY_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_AZ_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_YAW_RATE_IGNORE
)


def _pstl(
    c: Client, north: float, east: float, down: float, frame: int = 1, mask: int = _POS_ONLY
) -> Any:
    return c.mav.set_position_target_local_ned_encode(
        0, 1, 1, frame, mask, north, east, down, 0, 0, 0, 0, 0, 0, 0, 0
    )


def _sat(c: Client, q: list[float], rates: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> Any:
    return c.mav.set_attitude_target_encode(
        0, 1, 1, mavlink.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE, q, *rates, 0.0
    )


def test_mavlink_offboard_refused_without_setpoint_stream(vehicle: Vehicle) -> None:
    _take_off(vehicle, 1.0)
    ack, texts = vehicle.gcs.command(
        mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 6, 0
    )
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert texts


def test_mavlink_offboard_6dof_setpoint_combined_and_flown(vehicle: Vehicle) -> None:
    _take_off(vehicle, 1.0)
    c = vehicle.api  # MAVSDK-style API link
    # Level attitude with heading 80 deg (NED) and a 0.1 m step north.
    yaw = math.radians(80.0)
    q = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
    for _ in range(5):
        c.send(_pstl(c, 0.1, 0.0, -1.0))
        c.send(_sat(c, q))
        time.sleep(0.02)
    ack, texts = c.command(
        mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 6, 0
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    c.wait(lambda m: m.get_type() == "POSITION_TARGET_LOCAL_NED" and abs(m.x - 0.1) < 1e-6)
    snap = vehicle.sim.snapshot()
    assert snap.mode == FlightMode.OFFBOARD
    assert snap.setpoint is not None
    # NED (0.1, 0, -1) -> ENU (0, 0.1, 1); the attitude from SET_ATTITUDE_TARGET.
    np.testing.assert_allclose(snap.setpoint.position_m, [0.0, 0.1, 1.0], atol=1e-6)
    deadline = time.monotonic() + 10.0
    reached = False
    while time.monotonic() < deadline and not reached:
        c.send(_pstl(c, 0.1, 0.0, -1.0))
        c.send(_sat(c, q))
        for m in c.messages(0.02):
            if m.get_type() == "LOCAL_POSITION_NED" and abs(m.x - 0.1) < 0.01:
                reached = True
    assert reached
    turned = False
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and not turned:
        c.send(_pstl(c, 0.1, 0.0, -1.0))
        c.send(_sat(c, q))
        for m in c.messages(0.02):
            if m.get_type() == "ATTITUDE" and abs(m.yaw - yaw) < math.radians(1.0):
                turned = True
    assert turned
    hb = c.wait_type("HEARTBEAT")
    assert px4.decode_custom_mode(hb.custom_mode) == (6, 0)


def test_mavlink_offboard_bad_setpoints_ignored_with_statustext(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    bad = [
        (_pstl(c, math.nan, 0.0, -1.0), "x is not finite"),
        (_pstl(c, 0.0, 1e6, -1.0), "|y|"),
        (_pstl(c, 0.0, 0.0, -1.0, frame=mavlink.MAV_FRAME_GLOBAL), "frame"),
        (
            _pstl(c, 0.0, 0.0, -1.0, mask=_POS_ONLY | mavlink.POSITION_TARGET_TYPEMASK_FORCE_SET),
            "force",
        ),
        (_sat(c, [math.inf, 0.0, 0.0, 0.0]), "q[0] is not finite"),
        (_sat(c, [0.5, 0.0, 0.0, 0.0]), "|q|"),
        (_sat(c, [1.0, 0.0, 0.0, 0.0], (0.0, 0.0, 500.0)), "yaw_rate"),
    ]
    for msg, _ in bad:
        c.send(msg)
    texts = c.statustexts(2.0)
    for _, reason in bad:
        assert reason in texts
    assert (
        vehicle.sim.snapshot().setpoint is None
        or vehicle.sim.snapshot().mode != FlightMode.OFFBOARD
    )
    # None of them counts as a setpoint stream: offboard is still refused.
    ack, _ = c.command(
        mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 6, 0
    )
    assert ack.result == mavlink.MAV_RESULT_DENIED


# --------------------------------------------------------------------- robustness
def test_mavlink_garbage_bad_crc_unknown_ids_do_not_break_link(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    rng = np.random.default_rng(5)
    for _ in range(50):
        c.send_raw(rng.integers(0, 256, size=int(rng.integers(1, 300)), dtype=np.uint8).tobytes())
    good = c.mav.command_long_encode(
        1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, 148, 0, 0, 0, 0, 0, 0
    )
    buf = bytearray(good.pack(c.mav))
    buf[-1] ^= 0xFF  # bad CRC
    c.send_raw(bytes(buf))
    # A well-formed MAVLink 2 frame with an id no dialect knows (CRC unverifiable).
    c.send_raw(bytes([0xFD, 3, 0, 0, 7, 255, 190, 0x39, 0x30, 0x00, 1, 2, 3, 0xAB, 0xCD]))
    c.send_raw(b"\xfd" * 2000)
    c.send_raw(b"")
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert vehicle.endpoint.gcs.stats.bad_packets > 0
    c.wait_type("HEARTBEAT")


def test_mavlink_replies_to_whoever_sends(vehicle: Vehicle) -> None:
    # A third client (like QGC with udpout) talks to the GCS link from its own port.
    with _udp_socket() as sock:
        other = Client(sock, vehicle.endpoint.gcs_address)
        other.send(
            other.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        )
        ack, _ = other.command(mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        # It now gets the telemetry too, and the configured remote still does.
        other.wait_type("ATTITUDE")
        vehicle.gcs.wait_type("ATTITUDE")


# --------------------------------------------------------------------- onboard logs
def _log_entries(c: Client) -> list[Any]:
    c.drain()
    c.send(c.mav.log_request_list_encode(1, 1, 0, 0xFFFF))
    first = c.wait_type("LOG_ENTRY")
    entries = [first]
    while len(entries) < first.num_logs:
        entries.append(c.wait_type("LOG_ENTRY"))
    return entries


def _download(c: Client, entry: Any) -> bytes:
    data = bytearray(entry.size)
    have = [False] * ((entry.size + 89) // 90)
    c.drain()
    for _ in range(5):  # re-request what is missing, like QGC and MAVSDK
        missing = [i for i, h in enumerate(have) if not h]
        if not missing:
            break
        ofs = missing[0] * 90
        c.send(c.mav.log_request_data_encode(1, 1, entry.id, ofs, entry.size - ofs))
        for m in c.messages(3.0):
            if m.get_type() == "LOG_DATA" and m.id == entry.id and m.count > 0:
                data[m.ofs : m.ofs + m.count] = bytes(m.data[: m.count])
                have[m.ofs // 90] = True
                if all(have):
                    break
    c.send(c.mav.log_request_end_encode(1, 1))
    assert all(have), f"{have.count(False)} chunks missing"
    return bytes(data)


def test_mavlink_log_list_empty_then_flight_logged_downloaded_erased(
    vehicle: Vehicle, tmp_path: Path
) -> None:
    c = vehicle.gcs
    [empty] = _log_entries(c)
    assert (empty.num_logs, empty.size) == (0, 0)
    _take_off(vehicle, 0.5)
    ack, _ = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0.0, 21196.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.wait(
        lambda m: (
            m.get_type() == "HEARTBEAT" and not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        )
    )
    time.sleep(0.2)
    [entry] = _log_entries(c)
    assert entry.num_logs == 1 and entry.id == 0 and entry.size > 1000
    data = _download(c, entry)
    [path] = list(vehicle.log_dir.glob("*.ulg"))
    assert data == path.read_bytes()
    out = tmp_path / "downloaded.ulg"
    out.write_bytes(data)
    u = ULog(str(out))
    assert not u.file_corruption
    assert {
        "vehicle_local_position",
        "vehicle_attitude",
        "tilt_angles",
        "rotor_outputs",
        "battery_status",
        "vehicle_local_position_setpoint",
    } <= {d.name for d in u.data_list}
    assert u.msg_info_dict["sys_name"] == "VoliroX SIL"
    assert "VX_KP" in u.initial_parameters
    assert any("Armed" in m.message for m in u.logged_messages)
    # Reading past the end answers with an empty chunk.
    c.send(c.mav.log_request_data_encode(1, 1, 0, entry.size + 900, 90))
    assert c.wait_type("LOG_DATA", id=0).count == 0
    c.send(c.mav.log_erase_encode(1, 1))
    c.wait(lambda m: m.get_type() == "STATUSTEXT" and "erased 1" in m.text)
    [after] = _log_entries(c)
    assert after.num_logs == 0


def test_mavlink_log_request_unknown_id_statustext(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    c.send(c.mav.log_request_data_encode(1, 1, 7, 0, 90))
    assert "log 7" in c.statustexts(1.5)


def test_mavlink_non_finite_state_skips_samples_loop_survives(tmp_path: Path) -> None:
    import dataclasses

    from voliro_core.types import KinematicState

    sim = Simulator(VehicleModel.default(), seed=2)
    with _udp_socket() as sink:
        port = sink.getsockname()[1]
        endpoint = MavlinkEndpoint(
            sim,
            EndpointConfig(
                gcs_port=port, api_port=port, gcs_bind_port=0, api_bind_port=0, log_dir=None
            ),
        )
        real_snapshot = sim.snapshot

        def diverged() -> Any:
            nan3 = np.full(3, math.nan)
            est = KinematicState(
                position_m=nan3,
                velocity_m_s=nan3,
                quat_wxyz=np.full(4, math.nan),
                angular_velocity_rad_s=nan3,
            )
            return dataclasses.replace(real_snapshot(), estimate=est)

        sim.snapshot = diverged  # type: ignore[method-assign]
        with endpoint:
            for _ in range(300):  # 1.2 s of simulated time: every stream comes due
                sim.step_control_period()
                endpoint.on_tick(sim)
        assert endpoint.stream_errors > 0  # GLOBAL_POSITION_INT cannot carry NaN
        assert endpoint.gcs.stats.sent > 100  # the other streams still went out


def test_mavlink_log_request_end_stops_transfer_and_erase_refused_armed(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    vehicle.log_dir.mkdir(parents=True, exist_ok=True)
    (vehicle.log_dir / "log_0000_big.ulg").write_bytes(bytes(2_000_000))  # ~1 s at 2 MB/s
    [entry] = _log_entries(c)
    c.send(c.mav.log_request_data_encode(1, 1, entry.id, 0, 0xFFFFFFFF))
    c.wait_type("LOG_DATA", id=entry.id)
    c.send(c.mav.log_request_end_encode(1, 1))
    # Once a later command is answered, the end request was handled: no LOG_DATA after that.
    ack, _ = c.command(mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    assert not any(m.get_type() == "LOG_DATA" for m in c.messages(0.5))
    ack, _ = c.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1.0)
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED
    c.send(c.mav.log_erase_encode(1, 1))
    assert "log erase refused: vehicle is armed" in c.statustexts(1.5)
    assert (vehicle.log_dir / "log_0000_big.ulg").exists()


def test_mavlink_long_statustext_is_chunked_with_shared_id(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    # A refusal longer than 50 characters (the read-only parameter's reason).
    c.send(c.mav.param_set_encode(1, 1, b"CA_SV_TL0_MAXA", 0.0, mavlink.MAV_PARAM_TYPE_REAL32))
    chunks = [m for m in c.messages(1.5) if m.get_type() == "STATUSTEXT" and m.id != 0]
    assert len(chunks) >= 2
    assert len({m.id for m in chunks}) == 1
    assert [m.chunk_seq for m in chunks] == list(range(len(chunks)))
    assert "".join(m.text for m in chunks) == (
        "param CA_SV_TL0_MAXA refused: CA_SV_TL0_MAXA is read-only"
    )
