"""The PX4-like MAVLink endpoint over real UDP sockets, with pymavlink as the client: identity,
telemetry streams and their intervals, STATUSTEXT, TIMESYNC, the mission list, offboard
setpoints and bad input (garbage, bad CRC, unknown ids, NaN and out-of-range setpoints).
Commands, parameters and logs: test_mavlink_commands.py, _params.py, _logs.py; the running
vehicle: mavlink_vehicle.py.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mavlink_vehicle import Client, Vehicle, take_off, udp_socket
from voliro_core.mavlink import px4
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_sim.flight import FlightMode, Simulator
from voliro_sim.mavlink import telemetry
from voliro_sim.mavlink.endpoint import EndpointConfig, MavlinkEndpoint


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
    take_off(vehicle, 1.0)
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
    ack, _ = c.command(
        mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_CAMERA_INFORMATION
    )  # no camera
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
    take_off(vehicle, 1.0)
    ack, texts = vehicle.gcs.command(
        mavlink.MAV_CMD_DO_SET_MODE, float(mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED), 6, 0
    )
    assert ack.result == mavlink.MAV_RESULT_DENIED
    assert texts


def test_mavlink_offboard_6dof_setpoint_combined_and_flown(vehicle: Vehicle) -> None:
    take_off(vehicle, 1.0)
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
    # Still streaming while the next HEARTBEAT comes (1 Hz): without setpoints for
    # COM_OF_LOSS_T the vehicle leaves OFFBOARD, as PX4 does.
    hb = None
    deadline = time.monotonic() + 30.0
    while hb is None and time.monotonic() < deadline:
        c.send(_pstl(c, 0.1, 0.0, -1.0))
        c.send(_sat(c, q))
        hb = next((m for m in c.messages(0.02) if m.get_type() == "HEARTBEAT"), None)
    assert hb is not None, "no HEARTBEAT while streaming"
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
    with udp_socket() as sock:
        other = Client(sock, vehicle.endpoint.gcs_address)
        other.send(
            other.mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        )
        ack, _ = other.command(mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION, 1.0)
        assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        # It now gets the telemetry too, and the configured remote still does.
        other.wait_type("ATTITUDE")
        vehicle.gcs.wait_type("ATTITUDE")


def test_mavlink_api_link_without_remote_streams_only_to_a_client_that_talks() -> None:
    """``api_port=None`` (`run --api-port 0`): nothing is sent on the API link while nobody
    talks to it; a client that sends to its bind port (MAVSDK udpout) then gets the streams."""
    sim = Simulator(VehicleModel.default(), seed=2)
    with udp_socket() as gcs_sink, udp_socket() as client:
        config = EndpointConfig(
            gcs_port=gcs_sink.getsockname()[1], api_port=None, gcs_bind_port=0,
            api_bind_port=0, log_dir=None,
        )  # fmt: skip
        with MavlinkEndpoint(sim, config) as endpoint:
            for _ in range(300):  # 1.2 s of simulated time: every default stream comes due
                sim.step_control_period()
                endpoint.on_tick(sim)
            assert endpoint.api.stats.sent == 0
            assert endpoint.gcs.stats.sent > 100
            mav = mavlink.MAVLink(None, srcSystem=245, srcComponent=190)
            hb = mav.heartbeat_encode(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            client.sendto(hb.pack(mav), endpoint.api_address)
            client.settimeout(0.0)
            types: set[str] = set()
            parser = mavlink.MAVLink(None)
            for _ in range(300):
                sim.step_control_period()
                endpoint.on_tick(sim)
                try:
                    while True:
                        data = client.recv(65535)
                        types.update(m.get_type() for m in parser.parse_buffer(data) or [])
                except BlockingIOError:
                    pass
        assert {"HEARTBEAT", "ATTITUDE", "LOCAL_POSITION_NED"} <= types


def test_mavlink_each_link_has_its_own_sequence_numbers(monkeypatch: pytest.MonkeyPatch) -> None:
    """Each link is its own MAVLink channel, as each PX4 instance is: pymavlink's mavutil (a
    ground station's loss count: gaps in one sender's sequence numbers) counts no lost frame
    on the ground station's link while another client on the API link gets its own stream.
    With one counter for both links, every frame sent to the API link was a gap on this one."""
    from pymavlink import mavutil

    sim = Simulator(VehicleModel.default(), seed=2)
    with udp_socket() as probe:
        gcs_port = probe.getsockname()[1]
    before = mavutil.current_dialect
    monkeypatch.setenv("MAVLINK20", "1")  # MAVLink 2's common set: ESC_STATUS and ESC_INFO
    gcs = mavutil.mavlink_connection(
        f"udpin:127.0.0.1:{gcs_port}", source_system=255, dialect="common"
    )
    try:
        with udp_socket() as api_client:
            config = EndpointConfig(
                gcs_port=gcs_port, api_port=api_client.getsockname()[1], gcs_bind_port=0,
                api_bind_port=0, log_dir=None,
            )  # fmt: skip
            with MavlinkEndpoint(sim, config) as endpoint:
                # pymavlink's common.xml has no ESC_INFO / ESC_STATUS (PX4's has): frames that
                # mavutil cannot parse would count as lost
                for mid in (mavlink.MAVLINK_MSG_ID_ESC_INFO, mavlink.MAVLINK_MSG_ID_ESC_STATUS):
                    endpoint.set_stream_interval(endpoint.gcs, mid, -1)
                for _ in range(300):  # 1.2 s of simulated time: every default stream is due
                    sim.step_control_period()
                    endpoint.on_tick(sim)
                    endpoint.status(mavlink.MAV_SEVERITY_INFO, "to every link")
                    while gcs.recv_match(blocking=False) is not None:
                        pass
                assert endpoint.api.stats.sent > 100 and endpoint.gcs.stats.sent > 100
        while gcs.recv_match(blocking=True, timeout=0.2) is not None:
            pass
        assert gcs.mav_count == endpoint.gcs.stats.sent
        assert gcs.mav_loss == 0
    finally:
        gcs.close()
        monkeypatch.delenv("MAVLINK20")
        mavutil.set_dialect(before)  # a module global of mavutil's


def _sample_times(log_dir: Path, blocks: bool) -> tuple[list[int], list[list[int]], int]:
    """2 s of hover at 10x under ``endpoint_runner`` (``blocks``: with its compiled blocks,
    else one period per poll): the 50 Hz ATTITUDE_QUATERNION's time_boot_ms, the onboard
    log's timestamps of a fast and a slow topic, and the periods that ran compiled."""
    from pyulog import ULog
    from voliro_sim.mavlink.endpoint import endpoint_runner

    sim = Simulator(VehicleModel.default(), seed=3)
    sim.run_for(0.1)
    assert sim.arm().accepted and sim.takeoff(1.0).accepted
    while sim.mode != FlightMode.HOLD:
        sim.step_control_period()
    compiled = 0
    with udp_socket() as gcs_sink:
        config = EndpointConfig(
            gcs_port=gcs_sink.getsockname()[1], api_port=None, gcs_bind_port=0,
            api_bind_port=0, log_dir=log_dir,
        )  # fmt: skip
        with MavlinkEndpoint(sim, config) as endpoint:
            mid = mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
            for other in telemetry.STREAMS:  # only this stream: the sink is read at the end
                endpoint.set_stream_interval(endpoint.gcs, other, -1)
            endpoint.set_stream_interval(endpoint.gcs, mid, 20_000)
            runner = endpoint_runner(endpoint, 10.0)
            fast = runner.fast
            assert fast is not None
            if not blocks:
                runner.fast = None
            run = fast.run

            def counted(*args: Any, **kwargs: Any) -> int:
                nonlocal compiled
                done = run(*args, **kwargs)
                compiled += done
                return done

            fast.run = counted  # type: ignore[method-assign]
            runner.run(2.0)
            sim.disarm(force=True)
            endpoint.on_tick(sim)  # the log closes
        gcs_sink.settimeout(0.0)
        parser = mavlink.MAVLink(None)
        stamps = []
        try:
            while True:
                for m in parser.parse_buffer(gcs_sink.recv(65535)) or []:
                    if m.get_type() == "ATTITUDE_QUATERNION":
                        stamps.append(int(m.time_boot_ms))
        except BlockingIOError:
            pass
    (log,) = list(log_dir.rglob("*.ulg"))
    ulog = ULog(str(log), ["vehicle_angular_velocity", "vehicle_attitude"])
    logged = [d.data["timestamp"].tolist() for d in sorted(ulog.data_list, key=lambda d: d.name)]
    return stamps, logged, compiled


def test_mavlink_runner_blocks_keep_every_sample_at_its_period(tmp_path: Path) -> None:
    """At 10x ``endpoint_runner`` flies the control periods in compiled blocks (flight.runner)
    that end at the endpoint's next stream or log sample: the stream and the onboard log are
    sampled at exactly the periods of one period per poll, and most periods ran compiled."""
    stamps, logged, compiled = _sample_times(tmp_path / "blocks", blocks=True)
    ref_stamps, ref_logged, ref_compiled = _sample_times(tmp_path / "periods", blocks=False)
    assert ref_compiled == 0 and compiled > 0.5 * 2.0 * 250
    assert len(stamps) >= 95 and set(np.diff(stamps).tolist()) == {20}
    assert stamps == ref_stamps
    assert [len(ts) for ts in logged] == [len(ts) for ts in ref_logged]
    assert logged == ref_logged


def test_mavlink_non_finite_state_skips_samples_loop_survives(tmp_path: Path) -> None:
    import dataclasses

    from voliro_core.types import KinematicState

    sim = Simulator(VehicleModel.default(), seed=2)
    with udp_socket() as sink:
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
