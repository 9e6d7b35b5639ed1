"""VehicleStateTracker from MAVLink streams: simulator-like, PX4-like, and the JSON shape."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np
import pytest
from voliro_core.analysis.efficiency import rotor_force_b
from voliro_core.mavlink import frames
from voliro_core.mavlink.params import MAV_PARAM_TYPE_INT32, encode_param_value
from voliro_core.model import VehicleModel
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.state import VehicleState, VehicleStateTracker

mav: Any = DIALECT
MODEL = VehicleModel.default()
ENC = make_mav(None, 1, 1)
DEC = make_mav(None, 255, 190)
HOLD = (4 << 16) | (3 << 24)


def feed(tracker: VehicleStateTracker, *msgs: Any) -> None:
    for m in msgs:
        for parsed in DEC.parse_buffer(m.pack(ENC)) or []:
            tracker.apply(parsed)


def common_stream(armed: bool = True) -> list[Any]:
    q_ned = frames.quat_enu_flu_to_ned_frd(
        (math.cos(0.05), 0.0, 0.0, math.sin(0.05))
    )  # yaw 5.73 deg
    return [
        mav.MAVLink_heartbeat_message(29, 12, 1 | (128 if armed else 0), HOLD, 4, 3),
        mav.MAVLink_extended_sys_state_message(0, 2),
        mav.MAVLink_local_position_ned_message(1000, 1.0, 2.0, -1.5, 0.1, 0.2, -0.3),
        mav.MAVLink_attitude_quaternion_message(1000, *q_ned, 0.1, 0.2, 0.3),
        mav.MAVLink_position_target_local_ned_message(
            1000, 1, 3072, 1.0, 2.0, -1.2, 0, 0, 0, 0, 0, 0, 0, 0
        ),
        mav.MAVLink_attitude_target_message(
            1000, 64, list(frames.quat_enu_flu_to_ned_frd((1, 0, 0, 0))), 0, 0, 0, 0
        ),
        mav.MAVLink_battery_status_message(
            0, 0, 0, 2500, [24000] + [65535] * 9, 2000, 5000, 123, 87
        ),
    ]


def sim_stream() -> list[Any]:
    tilt = [0.1 * (i + 1) for i in range(6)] + [0.2 * (i + 1) for i in range(6)] + [0.0] * 46
    wrench = [1.0, 2.0, -39.0, 0.1, 0.2, 0.3, 1.5, 2.5, -38.0, 0.0, 0.0, 0.0] + [0.0] * 46
    esc = [
        mav.MAVLink_esc_status_message(b, 0, [5000] * 4, [24.0] * 4, [1.5] * 4) for b in (0, 4, 8)
    ]
    return [
        *common_stream(),
        mav.MAVLink_debug_float_array_message(1_000_000, b"TILT", 1, tilt),
        mav.MAVLink_debug_float_array_message(1_000_000, b"WRENCH", 2, wrench),
        *esc,
    ]


def px4_stream() -> list[Any]:
    params = []
    for n in range(6):
        params.append(
            mav.MAVLink_param_value_message(f"CA_SV_TL{n}_MINA".encode(), -90.0, 9, 100, 2 * n)
        )
        params.append(
            mav.MAVLink_param_value_message(f"CA_SV_TL{n}_MAXA".encode(), 90.0, 9, 100, 2 * n + 1)
        )
    outputs = [0.3] * 12 + [0.5, -0.5, 0.0, 1.0, -1.0, 0.25] + [0.0] * 14
    return [*common_stream(), *params, mav.MAVLink_actuator_output_status_message(0, 18, outputs)]


def test_state_sim_stream_fills_everything_in_enu_flu() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, *sim_stream())
    s = tr.snapshot()
    assert s.mode == "HOLD" and s.armed and s.landed is False and s.boot_time_ms == 1000
    assert s.position_m == pytest.approx([2.0, 1.0, 1.5])
    assert s.velocity_m_s == pytest.approx([0.2, 0.1, 0.3])
    assert s.angular_velocity_rad_s == pytest.approx([0.1, -0.2, -0.3])
    assert s.euler_deg == pytest.approx([0.0, 0.0, math.degrees(0.1)], abs=1e-4)
    assert (
        s.battery.voltage_v == 24.0 and s.battery.current_a == 20.0 and s.battery.remaining == 0.87
    )
    assert s.battery.energy_used_j == 12300.0  # 123 hJ
    assert [a.tilt_meas_rad for a in s.arms] == pytest.approx([0.1 * (i + 1) for i in range(6)])
    assert [a.tilt_cmd_rad for a in s.arms] == pytest.approx([0.2 * (i + 1) for i in range(6)])
    assert s.wrench is not None and s.wrench.desired_b == pytest.approx(
        [1.0, -2.0, 39.0, 0.1, -0.2, -0.3]
    )
    assert all(
        r.power_w == pytest.approx(36.0) for r in s.rotors
    ) and s.total_power_w == pytest.approx(432.0)
    assert s.setpoint is not None and s.setpoint.position_m == pytest.approx([2.0, 1.0, 1.2])
    assert s.tracking is not None and s.tracking.pos_err_m == pytest.approx(0.3, abs=1e-6)
    assert s.tracking.att_err_deg == pytest.approx(math.degrees(0.1), abs=1e-3)
    assert s.efficiency is not None
    # eta_P = P_ideal(||F_b||) / p: the least power for the rotors' net force (12 aligned
    # rotors sharing it) over the 432 W drawn; F_b from rpm thrust at the measured tilts
    thrust = [MODEL.c_f * (5000 * 2 * math.pi / 60) ** 2] * 12
    force_n = float(np.linalg.norm(rotor_force_b(MODEL, [0.1 * (i + 1) for i in range(6)], thrust)))
    assert s.efficiency.eta_p == pytest.approx(12 * MODEL.rotor_power_w(force_n / 12) / 432.0)
    # eta_f from rpm thrust and the measured tilts: all rotors equal, tilted arms waste force
    assert 0.0 < s.efficiency.eta_f < 1.0
    assert s.not_reported == []


def test_state_px4_stream_marks_missing_quantities_not_reported() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, *px4_stream())
    s = tr.snapshot()
    assert s.wrench is None
    assert all(a.tilt_meas_rad is None for a in s.arms)
    # servo output -1..1 over CA_SV_TL{n}_MINA..MAXA = -90..90 deg
    expected_deg = [45.0, -45.0, 0.0, 90.0, -90.0, 22.5]
    assert [a.tilt_cmd_rad for a in s.arms] == pytest.approx(
        [math.radians(d) for d in expected_deg]
    )
    assert all(r.rpm is None and r.power_w is None for r in s.rotors)
    assert {"wrench", "arms.tilt_meas_rad", "rotors.rpm", "rotors.power_w"} <= set(s.not_reported)
    assert s.total_power_w == pytest.approx(24.0 * 20.0)  # battery V * I without ESC telemetry
    # net force from the rotor outputs x full thrust at the commanded tilts
    thrust = [0.3 * MODEL.rotor_full_thrust_n] * 12
    force_n = float(
        np.linalg.norm(rotor_force_b(MODEL, [math.radians(d) for d in expected_deg], thrust))
    )
    assert s.efficiency is not None and s.efficiency.eta_p == pytest.approx(
        12 * MODEL.rotor_power_w(force_n / 12) / 480.0
    )
    assert s.efficiency.eta_f is not None  # from rotor outputs x full thrust and commanded tilt


def test_state_pwm_outputs_are_not_interpreted() -> None:
    tr = VehicleStateTracker(MODEL)
    outputs = [1500.0] * 18 + [0.0] * 14  # PX4 reporting PWM microseconds
    feed(tr, *common_stream(), mav.MAVLink_actuator_output_status_message(0, 18, outputs))
    s = tr.snapshot()
    assert all(a.tilt_cmd_rad is None for a in s.arms) and "efficiency.eta_f" in s.not_reported


def _int32_param(name: str, value: int, index: int) -> Any:
    bits = encode_param_value(value, MAV_PARAM_TYPE_INT32)  # PX4's bytewise encoding
    return mav.MAVLink_param_value_message(name.encode(), bits, MAV_PARAM_TYPE_INT32, 100, index)


def test_state_px4_pwm_outputs_read_through_output_functions() -> None:
    """A Pixhawk's PWM_MAIN group: servos 1..6 on outputs 1..6 (output 2 reversed), motors
    1..10 on outputs 7..16 with another range and PX4's thrust model."""
    params = [*px4_stream()[len(common_stream()) : -1]]  # CA_SV_TL -90..90 deg
    for k in range(1, 17):
        servo = k <= 6
        params += [
            _int32_param(f"PWM_MAIN_FUNC{k}", 200 + k if servo else 100 + k - 6, k),
            _int32_param(f"PWM_MAIN_MIN{k}", 1000 if servo else 1100, 20 + k),
            _int32_param(f"PWM_MAIN_MAX{k}", 2000 if servo else 1900, 40 + k),
        ]
    params += [
        _int32_param("PWM_MAIN_REV", 0b10, 60),
        mav.MAVLink_param_value_message(b"THR_MDL_FAC", 0.3, 9, 100, 61),
    ]
    servo_us = [1500.0, 1250.0, 1000.0, 2000.0, 1750.0, 900.0]  # the last below its range
    motor_us = [1500.0] * 9 + [1000.0]  # the last stopped (disarmed value under MIN)
    outputs = servo_us + motor_us + [0.0] * 16
    tr = VehicleStateTracker(MODEL)
    feed(tr, *common_stream(), *params, mav.MAVLink_actuator_output_status_message(0, 16, outputs))
    s = tr.snapshot()
    # 1250 us reversed = 1750 us = +0.5 -> 45 deg; 900 us is outside 1000..2000: not read
    assert [a.tilt_cmd_rad for a in s.arms[:5]] == pytest.approx(
        [math.radians(d) for d in (0.0, 45.0, -90.0, 90.0, 45.0)]
    )
    assert s.arms[5].tilt_cmd_rad is None
    # 1500 us of 1100..1900 = 0.5 of the output, thrust 0.3 * 0.25 + 0.7 * 0.5 = 0.425
    assert tr.rotor_output[:9] == pytest.approx([0.425] * 9)
    assert tr.rotor_output[9] == 0.0 and tr.rotor_output[10:] == [None, None]


def test_state_nothing_received_is_all_not_reported() -> None:
    s = VehicleStateTracker(MODEL).snapshot()
    assert s.link.state == "waiting" and s.position_m is None and s.efficiency is None
    assert {
        "position_m",
        "quat_wxyz",
        "battery.voltage_v",
        "setpoint",
        "wrench",
        "tracking",
    } <= set(s.not_reported)


def test_state_disarmed_has_no_efficiency() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, *common_stream(armed=False))
    assert tr.snapshot().efficiency is None


def test_state_attitude_fallback_without_quaternion() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, mav.MAVLink_attitude_message(10, 0.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0))  # heading east
    assert tr.snapshot().quat_wxyz == pytest.approx([1.0, 0.0, 0.0, 0.0], abs=1e-6)  # float32


def test_state_json_matches_api_shape() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, *sim_stream())
    data = json.loads(tr.snapshot().model_dump_json())
    assert set(data) == {
        "time_s", "boot_time_ms", "link", "mode", "armed", "landed", "position_m", "velocity_m_s",
        "global_position", "quat_wxyz", "euler_deg", "angular_velocity_rad_s", "battery",
        "rotors", "arms",
        "total_power_w", "setpoint", "wrench", "efficiency", "tracking", "recording", "executor",
        "not_reported", "stale", "rejected_messages", "armed_since_unix_s", "flight_time_s",
        "clock", "messages_seq", "messages",
    }  # fmt: skip
    assert set(data["link"]) == {"state", "url", "last_heartbeat_s", "autopilot"}
    assert set(data["battery"]) == {"voltage_v", "current_a", "remaining", "energy_used_j"}
    assert len(data["rotors"]) == 12 and set(data["rotors"][0]) == {
        "index",
        "rpm",
        "voltage_v",
        "current_a",
        "power_w",
    }
    assert [r["index"] for r in data["rotors"]] == list(range(1, 13))
    assert len(data["arms"]) == 6 and set(data["arms"][0]) == {
        "index",
        "tilt_cmd_rad",
        "tilt_meas_rad",
    }
    assert set(data["setpoint"]) == {"position_m", "quat_wxyz", "velocity_m_s"}
    assert set(data["wrench"]) == {"desired_b", "achieved_b"}
    assert set(data["efficiency"]) == {"eta_p", "eta_f"}
    assert set(data["tracking"]) == {"pos_err_m", "att_err_deg"}
    assert set(data["recording"]) == {"active", "flight_id", "state", "error", "path"}
    assert set(data["executor"]) == {
        "state",
        "trajectory_id",
        "progress",
        "elapsed_s",
        "duration_s",
        "message",
    }
    VehicleState.model_validate(data)


def test_state_int32_param_bytes_do_not_confuse_tilt_ranges() -> None:
    tr = VehicleStateTracker(MODEL)
    as_float = encode_param_value(3, MAV_PARAM_TYPE_INT32)
    feed(tr, mav.MAVLink_param_value_message(b"VX_TRAJ", as_float, MAV_PARAM_TYPE_INT32, 10, 0))
    assert all(v is None for v in tr.px4_outputs.tilt_min_deg)


def test_state_boot_time_follows_a_vehicle_reboot() -> None:
    tr = VehicleStateTracker(MODEL)
    feed(tr, mav.MAVLink_attitude_message(60_000, 0, 0, 0, 0, 0, 0))
    feed(tr, mav.MAVLink_attitude_message(59_990, 0, 0, 0, 0, 0, 0))  # reordered: ignored
    assert tr.snapshot().boot_time_ms == 60_000
    feed(tr, mav.MAVLink_attitude_message(1_000, 0, 0, 0, 0, 0, 0))  # rebooted
    assert tr.snapshot().boot_time_ms == 1_000


def test_state_part_times_and_home_follow_the_messages_that_set_them() -> None:
    """The recorder's topic encoders read these public fields: each part's vehicle time is
    that of the message that set it (a setpoint part marked ignored keeps its time)."""
    tracker = VehicleStateTracker(MODEL)
    assert tracker.home is None and tracker.position_time_ms is None
    assert not (tracker.has_attitude_quaternion or tracker.has_battery_status)
    feed(
        tracker,
        *common_stream(),
        mav.MAVLink_attitude_message(1010, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # ignored: quaternion
        mav.MAVLink_position_target_local_ned_message(
            1020, 1, 3072 | 0b111, 9.0, 9.0, 9.0, 0, 0, 0, 0, 0, 0, 0, 0
        ),  # position ignored
        mav.MAVLink_home_position_message(
            473977418, 85455939, 488000, 1.0, 2.0, -0.5, [1, 0, 0, 0], 0, 0, 0
        ),
    )
    assert tracker.has_attitude_quaternion and tracker.has_battery_status
    assert not tracker.has_tilt_array
    assert (tracker.position_time_ms, tracker.attitude_time_ms) == (1000, 1000)
    assert (tracker.sp_position_time_ms, tracker.sp_attitude_time_ms) == (1000, 1000)
    assert tracker.sp_position_m == pytest.approx((2.0, 1.0, 1.2))
    home = tracker.home
    assert home is not None
    assert (home.lat_deg, home.lon_deg, home.alt_amsl_m) == pytest.approx(
        (47.3977418, 8.5455939, 488.0)
    )
    assert (home.x_ned_m, home.y_ned_m, home.z_ned_m) == pytest.approx((1.0, 2.0, -0.5))
