"""Implausible telemetry (NaN, inf, out of range) is rejected at the tracker, counted per
message type and never shown as numbers: the state keeps the last good value, marked stale.

The tracker alone first (every checked message kind), then the whole path: a PX4-like peer
sending NaN attitude and position over real UDP to the real app under uvicorn.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import httpx
import pytest
from _support.gcs_server import GcsServer, make_settings
from _support.px4_peers import FakeVehicle
from _support.waiting import wait_for
from voliro_core.mavlink import frames
from voliro_core.mavlink.params import MAV_PARAM_TYPE_REAL32
from voliro_core.model import VehicleModel
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.state import VehicleStateTracker

mav: Any = DIALECT
MODEL = VehicleModel.default()
ENC = make_mav(None, 1, 1)
DEC = make_mav(None, 255, 190)
NAN, INF = math.nan, math.inf
YAW_RAD = 0.3
GOOD_Q_ENU = (math.cos(YAW_RAD / 2), 0.0, 0.0, math.sin(YAW_RAD / 2))
GOOD_Q_NED = frames.quat_enu_flu_to_ned_frd(GOOD_Q_ENU)


def feed(tracker: VehicleStateTracker, *msgs: Any) -> None:
    for m in msgs:
        for parsed in DEC.parse_buffer(m.pack(ENC)) or []:
            tracker.apply(parsed)


def attitude_q(q: tuple[float, ...], t_ms: int = 1000) -> Any:
    return mav.MAVLink_attitude_quaternion_message(t_ms, *q, 0.0, 0.0, 0.0)


def local_position(p: tuple[float, ...], v: tuple[float, ...] = (0.0, 0.0, 0.0)) -> Any:
    return mav.MAVLink_local_position_ned_message(1000, *p, *v)


# ---------------------------------------------------------------------- the tracker
def test_state_nan_attitude_rejected_keeps_last_good_marked_stale_then_recovers() -> None:
    tracker = VehicleStateTracker(MODEL)
    feed(tracker, attitude_q(GOOD_Q_NED))
    good = tracker.snapshot()
    for _ in range(3):
        feed(tracker, attitude_q((NAN, NAN, NAN, NAN), t_ms=2000))
    s = tracker.snapshot()
    assert s.rejected_messages == {"ATTITUDE_QUATERNION": 3}
    assert s.quat_wxyz == good.quat_wxyz and s.euler_deg == good.euler_deg
    assert s.euler_deg is not None and s.euler_deg[2] == pytest.approx(math.degrees(YAW_RAD))
    assert {"quat_wxyz", "euler_deg", "angular_velocity_rad_s"} <= set(s.stale)
    assert s.time_s == good.time_s  # a rejected message does not advance the vehicle clock
    feed(tracker, attitude_q(GOOD_Q_NED, t_ms=3000))
    assert tracker.snapshot().stale == []
    assert tracker.snapshot().rejected_messages == {"ATTITUDE_QUATERNION": 3}  # a history


def test_state_never_good_position_stays_none_not_zero() -> None:
    tracker = VehicleStateTracker(MODEL)
    feed(tracker, local_position((NAN, 0.0, -1.0)), local_position((INF, 0.0, -1.0)))
    s = tracker.snapshot()
    assert s.position_m is None and s.velocity_m_s is None
    assert "position_m" in s.not_reported and "position_m" in s.stale
    assert s.rejected_messages == {"LOCAL_POSITION_NED": 2}


@pytest.mark.parametrize(
    ("msg", "kind"),
    [
        (local_position((1.0e6, 0.0, 0.0)), "LOCAL_POSITION_NED"),  # 1000 km from home
        (local_position((0.0, 0.0, 0.0), (400.0, 0.0, 0.0)), "LOCAL_POSITION_NED"),
        (local_position((0.0, 0.0, 0.0), (250.0, 250.0, 0.0)), "LOCAL_POSITION_NED"),  # |v|
        (attitude_q((2.0, 0.0, 0.0, 0.0)), "ATTITUDE_QUATERNION"),  # norm 2
        (attitude_q((0.0, 0.0, 0.0, 0.0)), "ATTITUDE_QUATERNION"),
        (mav.MAVLink_attitude_quaternion_message(1, 1, 0, 0, 0, NAN, 0, 0), "ATTITUDE_QUATERNION"),
        (mav.MAVLink_attitude_message(1, NAN, 0.0, 0.0, 0, 0, 0), "ATTITUDE"),
        (mav.MAVLink_attitude_message(1, 0.0, 7.0, 0.0, 0, 0, 0), "ATTITUDE"),
        (
            mav.MAVLink_position_target_local_ned_message(
                1, 1, 3072, NAN, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0
            ),
            "POSITION_TARGET_LOCAL_NED",
        ),
        (mav.MAVLink_attitude_target_message(1, 64, [NAN, 0, 0, 0], 0, 0, 0, 0), "ATTITUDE_TARGET"),
        (
            mav.MAVLink_debug_float_array_message(1000, b"TILT", 1, [NAN] * 12 + [0.0] * 46),
            "DEBUG_FLOAT_ARRAY",
        ),
        (
            mav.MAVLink_debug_float_array_message(1000, b"WRENCH", 2, [INF] * 12 + [0.0] * 46),
            "DEBUG_FLOAT_ARRAY",
        ),
        (mav.MAVLink_esc_status_message(0, 0, [5000] * 4, [NAN] * 4, [1.0] * 4), "ESC_STATUS"),
        (
            mav.MAVLink_home_position_message(0, 0, 0, NAN, 0, 0, [1, 0, 0, 0], 0, 0, 0),
            "HOME_POSITION",
        ),
        (
            mav.MAVLink_param_value_message(b"CA_SV_TL0_MINA", NAN, MAV_PARAM_TYPE_REAL32, 1, 0),
            "PARAM_VALUE",
        ),
    ],
)
def test_state_implausible_message_rejected_and_counted(msg: Any, kind: str) -> None:
    tracker = VehicleStateTracker(MODEL)
    feed(tracker, msg)
    s = tracker.snapshot()
    assert s.rejected_messages == {kind: 1}
    assert tracker.messages_applied == 0
    assert "NaN" not in s.model_dump_json() and "Infinity" not in s.model_dump_json()


def test_state_ignored_setpoint_fields_may_hold_anything() -> None:
    """PX4 fills the type-masked (ignored) parts of a target with NaN; that is no fault."""
    tracker = VehicleStateTracker(MODEL)
    velocity_only = 0b110111000111 & ~0b111000  # position and acceleration ignored
    feed(
        tracker,
        mav.MAVLink_position_target_local_ned_message(
            1, 1, velocity_only, NAN, NAN, NAN, 0.5, 0, 0, NAN, NAN, NAN, 0, 0
        ),
        mav.MAVLink_attitude_target_message(1, 128, [NAN] * 4, 0, 0, 0, 0.5),
    )
    assert tracker.snapshot().rejected_messages == {}
    assert tracker.sp_velocity_m_s == pytest.approx(frames.ned_to_enu((0.5, 0.0, 0.0)))


# ---------------------------------------------------------------------- the whole path
@pytest.fixture
def gcs(tmp_path: Path, gcs_port: int) -> Iterator[GcsServer]:
    server = GcsServer(make_settings(tmp_path, gcs_port)).start()
    yield server
    server.stop()


def test_state_nan_from_vehicle_over_udp_never_reaches_api_as_numbers(
    gcs: GcsServer, fake_vehicle: FakeVehicle
) -> None:
    fake_vehicle.q_ned_frd = GOOD_Q_NED  # yawed; the setpoint (same stream) too
    with gcs.client() as c:

        def state() -> dict[str, Any]:
            r = c.get("/api/state")
            assert r.status_code == 200, r.text
            return dict(r.json())

        good = wait_for(
            lambda: (s := state())["euler_deg"] is not None and s["tracking"] is not None and s,
            20.0,
            "the vehicle's pose and setpoint",
        )
        assert good["euler_deg"][2] == pytest.approx(math.degrees(YAW_RAD), abs=1e-3)
        # the vehicle's estimator diverges: NaN attitude (and setpoint) and position
        fake_vehicle.q_ned_frd = (NAN, NAN, NAN, NAN)
        fake_vehicle.pos_ned = (NAN, NAN, NAN)
        bad = wait_for(
            lambda: (
                (s := state())["rejected_messages"].get("ATTITUDE_QUATERNION", 0) >= 3
                and s["rejected_messages"].get("LOCAL_POSITION_NED", 0) >= 3
                and s
            ),
            20.0,
            "three rejected attitude and position messages",
        )
        assert bad["rejected_messages"].get("ATTITUDE_TARGET", 0) >= 1
        # the last good values, not NaN-derived ones (0.00 deg error, 90 deg pitch)
        assert bad["euler_deg"] == pytest.approx(good["euler_deg"])
        assert bad["euler_deg"][1] == pytest.approx(0.0, abs=1e-6)
        assert bad["quat_wxyz"] == pytest.approx(good["quat_wxyz"])
        assert bad["position_m"] == pytest.approx(good["position_m"])
        assert bad["tracking"] == pytest.approx(good["tracking"])
        assert {"quat_wxyz", "euler_deg", "position_m", "setpoint", "tracking"} <= set(bad["stale"])
        # the vehicle recovers: fresh values, nothing stale, the counts stay as a history
        fake_vehicle.q_ned_frd = GOOD_Q_NED
        fake_vehicle.pos_ned = (3.0, 2.0, -1.5)
        fresh = wait_for(
            lambda: (s := state())["stale"] == [] and s["position_m"][0] == 2.0 and s,
            20.0,
            "the good stream to clear the stale marks",
        )
        assert fresh["rejected_messages"]["ATTITUDE_QUATERNION"] >= 3
        assert httpx.get(f"{gcs.url}/api/state", timeout=10.0).status_code == 200
