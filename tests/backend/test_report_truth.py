"""The report scores the attitude against the simulator's ground truth when recorded.

HIL_STATE_QUATERNION (simulation-only ground truth) is recorded as /vehicle/pose_truth; the
report's attitude errors use it when present (`attitude_source: "ground_truth"`), else the
estimate (`"estimate"`); positions always come from the estimate (LOCAL_POSITION_NED).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import pytest
from mcap.reader import make_reader
from voliro_core.mavlink import frames
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.frames import local_ned_to_global
from voliro_core.model import VehicleModel
from voliro_gcs.analysis import compute_report
from voliro_gcs.recorder import FlightRecorder, schemas
from voliro_gcs.state import VehicleStateTracker

MODEL = VehicleModel.default()
RATE_HZ = 50.0
IDENTITY = (1.0, 0.0, 0.0, 0.0)
HOME = (47.397742, 8.545594, 488.0)  # lat, lon deg, alt m AMSL
POS_ENU = (0.3, -0.2, 1.5)
EST_YAW_DEG, TRUE_YAW_DEG = 2.0, 5.0


def _yaw(deg: float) -> tuple[float, float, float, float]:
    h = math.radians(deg) / 2
    return (math.cos(h), 0.0, 0.0, math.sin(h))


def _hil(time_us: int, pos_enu: tuple[float, ...], q_enu: tuple[float, ...]) -> Any:
    lat, lon, alt = local_ned_to_global(frames.enu_to_ned(pos_enu), *HOME)
    q_ned = list(frames.quat_enu_flu_to_ned_frd(q_enu))
    return mavlink.MAVLink_hil_state_quaternion_message(
        time_us, q_ned, 0.0, 0.0, 0.0, round(lat * 1e7), round(lon * 1e7), round(alt * 1e3),
        0, 0, 0, 0, 0, 0, 0, 0,
    )  # fmt: skip


def _record(tmp_path: Path, catalog: Any, feed_cls: Any, truth: bool, home: bool = True) -> Path:
    rec = FlightRecorder(tmp_path / "flights", catalog, MODEL, compute_summary=False)
    tracker = VehicleStateTracker(MODEL)
    rec.tracker = tracker
    feed = feed_cls(tracker, rec)
    flight_id = rec.start("manual")
    if home:
        feed.send(
            mavlink.MAVLink_home_position_message(
                round(HOME[0] * 1e7), round(HOME[1] * 1e7), round(HOME[2] * 1e3),
                0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0], 0.0, 0.0, 0.0,
            )
        )  # fmt: skip
    for i in range(250):  # 5 s
        feed.step(
            1.0 / RATE_HZ, heartbeat=i % 10 == 0, pos_enu=POS_ENU, q_enu=_yaw(EST_YAW_DEG),
            sp_pos_enu=POS_ENU, sp_q_enu=IDENTITY,
        )  # fmt: skip
        if truth:
            feed.send(_hil(feed.boot_ms * 1000 + 250, POS_ENU, _yaw(TRUE_YAW_DEG)))
    rec.stop()
    return rec.path_of(flight_id)


def _truth_records(path: Path) -> list[dict[str, Any]]:
    with open(path, "rb") as f:
        return [
            json.loads(m.data)
            for _s, _c, m in make_reader(f).iter_messages(topics=[schemas.TOPIC_POSE_TRUTH])
        ]


def test_report_truth_attitude_scored_against_ground_truth_when_recorded(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    m = compute_report(_record(tmp_path, catalog, synthetic_feed, truth=True), MODEL).metrics
    assert m.attitude_source == "ground_truth"
    assert m.att_err_rms_deg == pytest.approx(TRUE_YAW_DEG, abs=1e-3)
    assert m.att_err_max_deg == pytest.approx(TRUE_YAW_DEG, abs=1e-3)
    assert m.pos_err_max_m == pytest.approx(0.0, abs=1e-6)  # position: the estimate's


def test_report_truth_estimate_used_without_ground_truth(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    path = _record(tmp_path, catalog, synthetic_feed, truth=False)
    assert _truth_records(path) == []
    report = compute_report(path, MODEL)
    assert report.metrics.attitude_source == "estimate"
    assert report.metrics.att_err_rms_deg == pytest.approx(EST_YAW_DEG, abs=1e-3)
    assert report.model_dump()["metrics"]["attitude_source"] == "estimate"  # the API field


def test_report_truth_recorded_as_pose_truth_with_vehicle_times(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    rows = _truth_records(_record(tmp_path, catalog, synthetic_feed, truth=True))
    assert len(rows) == 250
    r = rows[10]
    # 1e-7 deg lat/lon ~ 1.1 cm: the position is only that close.
    p = r["pose"]["position"]
    assert [p["x"], p["y"], p["z"]] == pytest.approx(POS_ENU, abs=0.012)
    o = r["pose"]["orientation"]
    q = (o["w"], o["x"], o["y"], o["z"])
    assert abs(sum(a * b for a, b in zip(q, _yaw(TRUE_YAW_DEG), strict=True))) == pytest.approx(
        1.0, abs=1e-9
    )
    boot_us = 11 * 20_000 + 250  # step 11 (1-based) at 20 ms each, +250 us
    expected = {"sec": boot_us // 1_000_000, "nsec": (boot_us % 1_000_000) * 1000}
    assert r["position_timestamp"] == r["orientation_timestamp"] == expected
    assert r["frame_id"] == "world"


def test_report_truth_not_recorded_before_home_position(
    tmp_path: Path, catalog: Any, synthetic_feed: Any
) -> None:
    path = _record(tmp_path, catalog, synthetic_feed, truth=True, home=False)
    assert _truth_records(path) == []
    assert compute_report(path, MODEL).metrics.attitude_source == "estimate"
