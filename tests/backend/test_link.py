"""MavlinkLink against the PX4-like UDP test peer (real MAVLink 2 over loopback UDP)."""

from __future__ import annotations

import asyncio
import math
import time
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest
from _support.waiting import wait_for_async
from voliro_core.model import VehicleModel
from voliro_core.types import Setpoint
from voliro_gcs.link import LinkTimeoutError, MavlinkLink, ParamError, mavutil_device
from voliro_gcs.link.dialect import DIALECT

MODEL = VehicleModel.default()


@pytest.fixture
async def link(gcs_port: int, fake_vehicle: Any) -> AsyncIterator[MavlinkLink]:
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    await lk.start()
    await lk.wait_connected(5.0)
    yield lk
    await lk.stop()


def test_link_url_forms_translate_to_pymavlink_devices() -> None:
    assert mavutil_device("udpin://127.0.0.1:14550") == ("udpin:127.0.0.1:14550", 57600)
    assert mavutil_device("udp://:14540") == ("udpin:0.0.0.0:14540", 57600)
    assert mavutil_device("tcp://10.0.0.2:5760")[0] == "tcp:10.0.0.2:5760"
    assert mavutil_device("serial:///dev/ttyACM0:921600") == ("/dev/ttyACM0", 921600)
    with pytest.raises(ValueError, match="not a MAVLink URL"):
        mavutil_device("http://example.org")
    with pytest.raises(ValueError, match="port"):
        mavutil_device("udpin://127.0.0.1:abc")


async def test_link_heartbeat_connects_and_fills_state_in_enu(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    assert link.link_state == "connected"
    assert link.target_system == 1
    await wait_for_async(
        lambda: (
            link.state.snapshot().position_m is not None
            and link.state.snapshot().wrench is not None
        ),
        3.0,
        "position and wrench in the state",
    )
    s = link.state.snapshot(time.monotonic())
    assert s.link.autopilot == "PX4"
    assert s.mode == "HOLD"
    assert s.position_m == pytest.approx([2.0, 1.0, 1.5])  # NED (1, 2, -1.5) -> ENU
    assert s.velocity_m_s == pytest.approx([0.2, 0.1, 0.3])
    assert s.link.last_heartbeat_s is not None and s.link.last_heartbeat_s < 1.0


async def test_link_requests_streams_with_set_message_interval(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    def intervals() -> dict[int, float]:
        return {
            int(m.param1): m.param2
            for m in list(fake_vehicle.received)
            if m.get_type() == "COMMAND_LONG" and m.command == DIALECT.MAV_CMD_SET_MESSAGE_INTERVAL
        }

    await wait_for_async(
        lambda: len(intervals()) >= len(link.stream_rates_hz), 3.0, "a message interval per stream"
    )
    got = intervals()
    assert got[DIALECT.MAVLINK_MSG_ID_ATTITUDE_QUATERNION] == pytest.approx(1e6 / 50.0)
    assert DIALECT.MAVLINK_MSG_ID_ESC_STATUS in got


async def test_link_arm_accepted_changes_armed_state(link: MavlinkLink) -> None:
    ack = await link.arm()
    assert ack.accepted and ack.result_name == "MAV_RESULT_ACCEPTED"
    await wait_for_async(lambda: link.state.snapshot().armed, 3.0, "armed state")


async def test_link_arm_refused_returns_statustext_reason(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    fake_vehicle.refuse_arm_reason = "Arming denied: not landed"
    ack = await link.arm()
    assert not ack.accepted
    assert ack.result_name == "MAV_RESULT_DENIED"
    assert "not landed" in ack.reason


async def test_link_command_without_ack_times_out_after_retries(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    fake_vehicle.ack_commands = False
    before = sum(1 for m in fake_vehicle.received if m.get_type() == "COMMAND_LONG")
    with pytest.raises(LinkTimeoutError, match="no COMMAND_ACK"):
        await link.command_long(
            DIALECT.MAV_CMD_COMPONENT_ARM_DISARM, [1.0], timeout_s=0.1, retries=2
        )
    sent = [m for m in fake_vehicle.received if m.get_type() == "COMMAND_LONG"][before:]
    arms = [m for m in sent if m.command == DIALECT.MAV_CMD_COMPONENT_ARM_DISARM]
    assert [m.confirmation for m in arms] == [0, 1, 2]


async def test_link_set_mode_offboard_reaches_vehicle(link: MavlinkLink) -> None:
    assert (await link.set_mode("OFFBOARD")).accepted
    await wait_for_async(lambda: link.state.snapshot().mode == "OFFBOARD", 3.0, "OFFBOARD mode")
    with pytest.raises(ValueError, match="unknown PX4 mode"):
        await link.set_mode("BOGUS")


async def test_link_params_list_get_set_and_refusal(link: MavlinkLink) -> None:
    params = await link.param_list()
    names = {p.name for p in params}
    assert {"MPC_XY_VEL_MAX", "VX_TRAJ", "CA_SV_TL0_MINA"} <= names
    traj = await link.param_get("VX_TRAJ")
    assert traj.type == "int32" and traj.value == 2  # PX4 bytewise int32 encoding decoded
    assert (await link.param_set("VX_TRAJ", 4)).value == 4
    assert (await link.param_set("MPC_XY_VEL_MAX", 8.5)).value == pytest.approx(8.5)
    with pytest.raises(ParamError, match="out of range"):
        await link.param_set("MPC_XY_VEL_MAX", 50.0)
    with pytest.raises(ParamError, match="unknown"):
        await link.param_get("NO_SUCH_PARAM", timeout_s=0.1, retries=1)


async def test_link_param_refusal_in_whole_chunks_is_given_verbatim(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    # 100 bytes: PX4 sends two full chunks and no closing one (MavlinkStreamStatustext).
    reason = "VX_TRAJ: value -5 refused, the trajectory index must be between 0 and 4 (PX4)."
    reason = reason.ljust(100, "!")
    fake_vehicle.refuse_params["VX_TRAJ"] = reason
    with pytest.raises(ParamError) as refused:
        await link.param_set("VX_TRAJ", -5)
    assert str(refused.value) == reason


async def test_link_log_download_recovers_dropped_chunks(
    gcs_port: int, tmp_path: Path, vehicle_factory: Any
) -> None:
    peer = vehicle_factory(log_sizes=(5000, 200), drop_log_chunks=frozenset({3, 17, 55}))
    async with MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL) as lk:
        await lk.wait_connected(5.0)
        entries = await lk.log_list()
        assert [(e.id, e.size_bytes) for e in entries] == [(0, 5000), (1, 200)]
        seen: list[int] = []
        dl = await lk.log_download(
            0, tmp_path / "log0.ulg", progress=lambda r, n: seen.append(r), stall_s=0.2
        )
        assert dl.state == "done"
        assert (tmp_path / "log0.ulg").read_bytes() == peer.log_data[0]
        assert seen[-1] == 5000 and not (tmp_path / "log0.ulg.part").exists()


async def test_link_setpoint_sent_in_ned_frd(link: MavlinkLink, fake_vehicle: Any) -> None:
    sp = Setpoint.hold(position_m=[1.0, 2.0, 3.0], quat_wxyz=[1.0, 0.0, 0.0, 0.0])
    sp.velocity_m_s[:] = [0.5, 0.0, 0.0]
    link.send_setpoint_6dof(sp)

    def got(kind: str):  # type: ignore[no-untyped-def]
        return [m for m in list(fake_vehicle.received) if m.get_type() == kind]

    await wait_for_async(
        lambda: got("SET_POSITION_TARGET_LOCAL_NED") and got("SET_ATTITUDE_TARGET"),
        3.0,
        "both setpoint messages at the vehicle",
    )
    pos = got("SET_POSITION_TARGET_LOCAL_NED")[-1]
    assert (pos.x, pos.y, pos.z) == pytest.approx((2.0, 1.0, -3.0))
    assert (pos.vx, pos.vy) == pytest.approx((0.0, 0.5))
    att = got("SET_ATTITUDE_TARGET")[-1]
    assert att.q == pytest.approx(
        [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)], abs=1e-6
    )


async def test_link_silence_shows_lost_within_2s_then_back(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    changes: list[tuple[str, str, float]] = []
    link.add_link_listener(lambda old, new: changes.append((old, new, time.monotonic())))
    fake_vehicle.pause()
    paused_at = time.monotonic()
    await wait_for_async(lambda: link.link_state == "lost", 4.0, "link lost")
    lost_at = next(t for old, new, t in changes if new == "lost")
    assert lost_at - paused_at < 2.0
    assert link.state.snapshot().link.state == "lost"
    fake_vehicle.resume()
    await wait_for_async(lambda: link.link_state == "connected", 4.0, "link back")
    assert [(o, n) for o, n, _ in changes] == [("connected", "lost"), ("lost", "connected")]


async def test_link_listeners_see_every_message_with_raw_bytes(link: MavlinkLink) -> None:
    seen: list[tuple[str, int, int]] = []
    link.add_listener(lambda m, t_ns: seen.append((m.get_type(), len(m.get_msgbuf()), t_ns)))
    await asyncio.sleep(0.3)
    kinds = {k for k, _, _ in seen}
    assert {"HEARTBEAT", "ESC_STATUS", "DEBUG_FLOAT_ARRAY", "LOCAL_POSITION_NED"} <= kinds
    times = [t for _, _, t in seen]
    assert times == sorted(times)
    assert all(n > 0 for _, n, _ in seen)


HOME_ALT_AMSL_M = 488.0


def _answer_home_requests(vehicle: Any) -> None:
    """Make the peer answer REQUEST_MESSAGE HOME_POSITION as PX4 does (it never streams it)."""
    answer = vehicle._answer

    def with_home(m: Any) -> None:
        if m.get_type() == "COMMAND_LONG" and m.command == 512 and int(m.param1) == 242:
            vehicle._ack(m.command, DIALECT.MAV_RESULT_ACCEPTED)
            vehicle.send(
                DIALECT.MAVLink_home_position_message(
                    473977420, 85455940, int(HOME_ALT_AMSL_M * 1000), 0, 0, 0,
                    [1.0, 0.0, 0.0, 0.0], 0, 0, 0,
                )
            )  # fmt: skip
            return
        answer(m)

    vehicle._answer = with_home


def _takeoffs(vehicle: Any) -> list[Any]:
    return [m for m in vehicle.received if m.get_type() == "COMMAND_LONG" and m.command == 22]


async def test_link_takeoff_right_after_connect_sends_amsl_altitude(
    gcs_port: int, fake_vehicle: Any
) -> None:
    _answer_home_requests(fake_vehicle)
    async with MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL) as lk:
        await lk.wait_connected(5.0)
        ack = await lk.takeoff(1.5)  # at once: before any HOME_POSITION stream could arrive
    assert ack.accepted
    assert _takeoffs(fake_vehicle)[-1].param7 == pytest.approx(HOME_ALT_AMSL_M + 1.5, abs=1e-3)
    requests = [
        m for m in fake_vehicle.received if m.get_type() == "COMMAND_LONG" and m.command == 512
    ]
    assert requests and int(requests[0].param1) == 242  # asked for on connect


async def test_link_takeoff_without_home_position_refused_not_sent_relative(
    link: MavlinkLink, fake_vehicle: Any
) -> None:
    from voliro_gcs.link import LinkError

    with pytest.raises(LinkError, match="home position"):
        await link.takeoff(1.5)
    assert _takeoffs(fake_vehicle) == []  # never 1.5 m "AMSL"
    assert (await link.takeoff(None)).accepted  # the vehicle's own take-off altitude
    assert math.isnan(_takeoffs(fake_vehicle)[-1].param7)


async def test_link_px4_pwm_outputs_give_commanded_tilt_after_the_parameter_list(
    gcs_port: int, vehicle_factory: Any
) -> None:
    """PX4 without the tilt debug array, outputs in microseconds: the commanded tilt comes from
    the servo outputs once the parameter list has brought PWM_MAIN_FUNC/MIN/MAX/REV."""
    peer = vehicle_factory(with_debug_arrays=False, with_esc=False, pwm_outputs=True)
    lk = MavlinkLink(f"udpin://127.0.0.1:{gcs_port}", MODEL)
    await lk.start()
    try:
        await lk.wait_connected(5.0)
        await lk.param_list()
        await wait_for_async(
            lambda: all(a.tilt_cmd_rad is not None for a in lk.state.snapshot().arms),
            3.0,
            "a tilt command on every arm",
        )
        s = lk.state.snapshot()
        assert [a.tilt_cmd_rad for a in s.arms] == pytest.approx(peer.tilt_cmd, abs=2e-3)
        assert all(a.tilt_meas_rad is None for a in s.arms)
        assert "arms.tilt_meas_rad" in s.not_reported
    finally:
        await lk.stop()
