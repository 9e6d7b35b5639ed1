"""VehicleState.global_position: GLOBAL_POSITION_INT and where it is from home (the Live map)."""

from __future__ import annotations

from typing import Any

import pytest
from voliro_core.mavlink import frames
from voliro_core.model import VehicleModel
from voliro_gcs.link.dialect import DIALECT, make_mav
from voliro_gcs.state import VehicleStateTracker

mav: Any = DIALECT
MODEL = VehicleModel.default()
ENC = make_mav(None, 1, 1)
DEC = make_mav(None, 255, 190)
HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home


def feed(tracker: VehicleStateTracker, *msgs: Any) -> None:
    for m in msgs:
        for parsed in DEC.parse_buffer(m.pack(ENC)) or []:
            tracker.apply(parsed)


def global_position_int(lat_deg: float, lon_deg: float, alt_m: float, t_ms: int = 1000) -> Any:
    return mav.MAVLink_global_position_int_message(
        t_ms, round(lat_deg * 1e7), round(lon_deg * 1e7), round(alt_m * 1000), 1500, 0, 0, 0, 0
    )


def home_position() -> Any:
    lat, lon, alt = HOME
    return mav.MAVLink_home_position_message(
        round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0.0, 0.0, 0.0, [1, 0, 0, 0], 0, 0, 0
    )


def test_global_position_none_without_gps() -> None:
    tracker = VehicleStateTracker(MODEL)
    feed(tracker, home_position())
    assert tracker.snapshot().global_position is None


def test_global_position_east_north_of_home_by_px4_projection() -> None:
    tracker = VehicleStateTracker(MODEL)
    # 12 m north, 5 m east of home, through PX4's reprojection (the simulator's encoder)
    lat, lon, alt = frames.local_ned_to_global((12.0, 5.0, -1.5), *HOME)
    feed(tracker, global_position_int(lat, lon, alt))
    gp = tracker.snapshot().global_position
    assert gp is not None and gp.east_m is None and gp.north_m is None  # no home yet
    assert gp.lat_deg == pytest.approx(lat, abs=1e-7)
    feed(tracker, home_position())
    gp = tracker.snapshot().global_position
    assert gp is not None
    # degE7 on the wire: ~1.1 cm of quantisation
    assert gp.north_m == pytest.approx(12.0, abs=0.02)
    assert gp.east_m == pytest.approx(5.0, abs=0.02)
    assert gp.alt_amsl_m == pytest.approx(489.5, abs=1e-3)
    assert (gp.home_lat_deg, gp.home_lon_deg) == pytest.approx(HOME[:2], abs=1e-7)


def test_global_position_off_the_globe_rejected_and_stale() -> None:
    tracker = VehicleStateTracker(MODEL)
    feed(tracker, global_position_int(47.0, 8.0, 400.0))
    bad = mav.MAVLink_global_position_int_message(1100, 95 * 10**7, 0, 0, 0, 0, 0, 0, 0)
    feed(tracker, bad)
    s = tracker.snapshot()
    assert s.rejected_messages == {"GLOBAL_POSITION_INT": 1}
    assert "global_position" in s.stale
    assert s.global_position is not None and s.global_position.lat_deg == pytest.approx(47.0)
