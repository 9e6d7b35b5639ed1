"""The onboard log in PX4's uORB formats, read back with pyulog (a reader nobody here wrote).

The formats are PX4's msg/*.msg definitions in ``uorb_msgs``; the layout rule (sorted by
element size, padded to 8 bytes) is checked against the formats a real PX4 logger wrote
(tests/data/px4), and the simulator's log against the definitions, topic by topic.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from voliro_core.mavlink.frames import global_to_local_ned
from voliro_core.mavlink.px4 import AutoSubMode, MainMode, NavState, nav_state_of
from voliro_core.model import VehicleModel
from voliro_sim.flight import FlightMode, Simulator
from voliro_sim.mavlink import modes
from voliro_sim.mavlink.log_topics import OWN_TOPICS
from voliro_sim.mavlink.onboard_log import (
    FlightLogger,
    LogStore,
    px4_info,
    vehicle_uuid,
    version_release_number,
)
from voliro_sim.mavlink.telemetry import Home
from voliro_sim.mavlink.uorb_msgs import PX4_TOPICS, MsgField, px4_topic_fields, ulog_fields

REAL_PX4_LOG = Path(__file__).resolve().parents[1] / "data" / "px4" / "sample_log_small.ulg"
# PX4's Logger::write_version keys (src/modules/logger/logger.cpp) that Flight Review reads.
WALL_CLOCK_AT_START_S: list[float] = []  # set by the fixture
PX4_INFO_KEYS = {
    "ver_sw", "ver_sw_release", "ver_hw", "sys_name", "sys_os_name", "sys_os_ver",
    "sys_os_ver_release", "sys_toolchain", "sys_toolchain_ver", "sys_mcu", "ver_data_format",
    "sys_uuid", "time_ref_utc",
}  # fmt: skip


@pytest.fixture(scope="module")
def sim_log(tmp_path_factory: pytest.TempPathFactory) -> tuple[ULog, Simulator]:
    sim = Simulator(VehicleModel.default(), seed=3)
    store = LogStore(tmp_path_factory.mktemp("ulog"))
    info = px4_info("1.2.3", "VOLIRO_SIM", vehicle_uuid(1))
    logger = FlightLogger(store, info, sim.params.as_dict, sim.model, Home(),
                          sim.params.type_of)  # fmt: skip
    assert sim.arm().accepted
    WALL_CLOCK_AT_START_S.append(time.time() - 1e-6)  # time_ns -> us may round down
    logger.start(sim.snapshot().boot_time_us)
    assert sim.takeoff(1.0).accepted
    sim.params.add_listener(logger.parameter_changed)
    while sim.time_s < 4.0:
        if sim.time_s >= 2.0 and sim.params.get("VX_KP") != 30.0:
            assert sim.params.set("VX_KP", 30.0) is None  # a change in flight
        sim.step_control_period()
        snap = sim.snapshot()
        if logger.due(snap.time_s):
            logger.sample(snap)
    logger.close()
    [entry] = store.entries()
    return ULog(str(entry.path)), sim


def test_uorb_layout_reproduces_the_formats_of_a_real_px4_log() -> None:
    real = ULog(str(REAL_PX4_LOG))
    checked = 0
    for name, fmt in real.message_formats.items():
        sizes = {t: s for t, (_, s, _) in ULog._UNPACK_TYPES.items()}
        if any(t not in sizes for t, _, _ in fmt.fields):
            continue  # a nested type: not part of the rule
        fields = [MsgField(t, n, max(1, c), sizes[t]) for t, c, n in fmt.fields
                  if not n.startswith("_padding")]  # fmt: skip
        logged = [(f"{t}[{c}]" if c else t, n) for t, c, n in fmt.fields]
        assert ulog_fields(fields) == logged, name
        checked += 1
    assert checked > 50  # the rule held for the real log's formats, not for a handful


def test_onboard_log_every_topic_parses_with_px4_fields(sim_log: tuple[ULog, Simulator]) -> None:
    u, _ = sim_log
    assert not u.file_corruption
    logged = {d.name: d for d in u.data_list}
    assert set(logged) == set(PX4_TOPICS) | set(OWN_TOPICS)
    for name in PX4_TOPICS:
        expected = [(t.split("[")[0], int(t.split("[")[1][:-1]) if "[" in t else 0, n)
                    for t, n in px4_topic_fields(name)]  # fmt: skip
        assert u.message_formats[name].fields == expected, name
        data = logged[name]
        assert len(data.data["timestamp"]) > 0 and data.multi_id == 0, name


def test_onboard_log_vehicle_status_has_px4_enum_values(sim_log: tuple[ULog, Simulator]) -> None:
    u, _ = sim_log
    st = u.get_dataset("vehicle_status").data
    # The take-off (AUTO.TAKEOFF), then HOLD (AUTO.LOITER) at 1 m.
    nav = st["nav_state"]
    changes = [int(n) for i, n in enumerate(nav) if i == 0 or n != nav[i - 1]]
    assert changes == [NavState.AUTO_TAKEOFF, NavState.AUTO_LOITER]
    assert set(np.unique(st["arming_state"])) == {2}  # ARMING_STATE_ARMED
    assert set(np.unique(st["vehicle_type"])) == {1}  # VEHICLE_TYPE_ROTARY_WING
    assert set(np.unique(st["system_type"])) == {29}  # MAV_TYPE_DODECAROTOR
    assert not np.any(st["is_vtol"])


def test_nav_state_of_simulator_modes_is_px4_navigation_state() -> None:
    expected = {
        FlightMode.IDLE: 4, FlightMode.HOLD: 4, FlightMode.TAKEOFF: 17, FlightMode.LAND: 18,
        FlightMode.OFFBOARD: 14, FlightMode.MISSION: 3, FlightMode.RTL: 5,
        FlightMode.PLAYBACK: 23,  # AUTO.EXTERNAL1, an externally registered mode
    }  # fmt: skip
    for mode, nav in expected.items():
        assert nav_state_of(*modes.px4_mode_of(mode)) == nav, mode
    assert nav_state_of(MainMode.AUTO, AutoSubMode.RTL) == 5
    assert nav_state_of(MainMode.POSCTL) == 2
    with pytest.raises(ValueError, match="no PX4 nav_state"):
        nav_state_of(MainMode.AUTO, 7)


def test_onboard_log_info_and_parameters_typed_as_px4(sim_log: tuple[ULog, Simulator]) -> None:
    u, sim = sim_log
    assert set(u.msg_info_dict) >= PX4_INFO_KEYS
    assert u.get_version_info() == (1, 2, 3, 255)
    types = u._msg_info_dict_types  # pyulog keeps the ULog type of each info key here
    assert types["ver_sw_release"] == "uint32_t" and types["ver_data_format"] == "int32_t"
    assert u.msg_info_dict["ver_data_format"] == 2
    assert u.msg_info_dict["sys_name"] == "PX4"
    assert [(name, value) for _, name, value in u.changed_parameters] == [("VX_KP", 30.0)]
    for name, value in u.initial_parameters.items():
        kind = int if sim.params.type_of(name) == "int32" else float
        assert type(value) is kind, (name, value)


def test_version_release_number_encodes_px4_version_and_type() -> None:
    assert version_release_number("1.2.3") == 0x010203FF
    assert version_release_number("0.1.0.dev2") == 0x00010000
    assert version_release_number("abc") == 0


def test_onboard_log_battery_gps_and_global_position_agree(
    sim_log: tuple[ULog, Simulator],
) -> None:
    u, sim = sim_log
    bat = u.get_dataset("battery_status").data
    b = sim.model.params.battery
    capacity_mah = b.capacity_mah_per_pack * b.packs_parallel
    np.testing.assert_allclose(bat["discharged_mah"], (1 - bat["remaining"]) * capacity_mah,
                               rtol=1e-4, atol=1e-3)  # fmt: skip
    assert bat["discharged_mah"][-1] > bat["discharged_mah"][0] >= 0.0
    assert np.all(bat["connected"] == 1)
    home = Home()
    pos = u.get_dataset("vehicle_local_position").data
    glob = u.get_dataset("vehicle_global_position").data
    n, e, d = global_to_local_ned(glob["lat"][-1], glob["lon"][-1], glob["alt"][-1],
                                  home.lat_deg, home.lon_deg, home.alt_amsl_m)  # fmt: skip
    assert (n, e, d) == pytest.approx((pos["x"][-1], pos["y"][-1], pos["z"][-1]), abs=0.01)
    gps = u.get_dataset("vehicle_gps_position").data
    assert gps["altitude_msl_m"][-1] == pytest.approx(home.alt_amsl_m + 1.0, abs=0.1)
    assert np.all(gps["fix_type"] == 3)
    utc_s = gps["time_utc_usec"] * 1e-6
    assert np.allclose(np.diff(utc_s), np.diff(gps["timestamp"]) * 1e-6)  # simulated time
    assert WALL_CLOCK_AT_START_S[0] <= utc_s[0] <= time.time()  # the wall clock at arming
    # Hovering: the ideal accelerometer reads about +g up, i.e. -g along FRD z.
    acc_z = u.get_dataset("sensor_combined").data["accelerometer_m_s2[2]"]
    assert float(np.median(acc_z[-50:])) == pytest.approx(-sim.model.gravity_m_s2, rel=0.05)
