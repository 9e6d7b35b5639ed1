"""The ULog writer and the per-flight logger, read back with pyulog (a reader nobody here wrote)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from pyulog import ULog
from voliro_core.model import VehicleModel
from voliro_sim.flight import Simulator
from voliro_sim.mavlink.onboard_log import FlightLogger, LogStore
from voliro_sim.mavlink.ulog import ULogError, ULogWriter


def test_ulog_writer_topics_info_params_logged_strings_parse(tmp_path: Path) -> None:
    path = tmp_path / "a.ulg"
    w = ULogWriter(path, start_timestamp_us=1_000)
    w.add_topic("vehicle_attitude", [("float[4]", "q"), ("uint8_t", "flag")])
    w.add_topic("battery_status", [("float", "voltage_v"), ("int32_t", "count")])
    w.add_info("sys_name", "VoliroX SIL")
    w.add_info("ver_sw", "abc123")
    w.add_parameter("VX_KP", 25.5)
    w.add_parameter("VX_TRAJ", 3)
    for i in range(10):
        w.write("vehicle_attitude", 1_000 + 1_000 * i, [[1.0, 0.0, 0.0, 0.5 * i], i])
        w.write("battery_status", 1_500 + 1_000 * i, [24.0 - 0.1 * i, -i])
    w.log_message(4, 5_000, "Offboard setpoint rejected")
    w.sync()
    w.close()

    u = ULog(str(path))
    assert not u.file_corruption
    assert u.start_timestamp == 1_000
    att = u.get_dataset("vehicle_attitude").data
    np.testing.assert_array_equal(att["timestamp"], 1_000 + 1_000 * np.arange(10))
    np.testing.assert_allclose(att["q[3]"], 0.5 * np.arange(10))
    np.testing.assert_array_equal(att["flag"], np.arange(10))
    bat = u.get_dataset("battery_status").data
    np.testing.assert_allclose(bat["voltage_v"], 24.0 - 0.1 * np.arange(10), rtol=1e-6)
    np.testing.assert_array_equal(bat["count"], -np.arange(10))
    assert u.msg_info_dict["sys_name"] == "VoliroX SIL"
    assert u.msg_info_dict["ver_sw"] == "abc123"
    assert u.initial_parameters == {"VX_KP": 25.5, "VX_TRAJ": 3}
    [msg] = u.logged_messages
    assert msg.message == "Offboard setpoint rejected"
    assert msg.log_level_str() == "WARNING"


def test_ulog_writer_file_without_samples_parses(tmp_path: Path) -> None:
    w = ULogWriter(tmp_path / "empty.ulg", 0)
    w.add_topic("t", [("float", "x")])
    w.close()
    u = ULog(str(tmp_path / "empty.ulg"))
    assert [f for f in u.message_formats] == ["t"]


def test_ulog_writer_bad_definitions_raise_naming_problem(tmp_path: Path) -> None:
    w = ULogWriter(tmp_path / "x.ulg", 0)
    with pytest.raises(ULogError, match="unknown ULog field type"):
        w.add_topic("t", [("float32", "x")])
    w.add_topic("t", [("float[3]", "v")])
    with pytest.raises(ULogError, match="declared twice"):
        w.add_topic("t", [("float", "x")])
    with pytest.raises(ULogError, match="expected 3 values"):
        w.write("t", 0, [[1.0, 2.0]])
    with pytest.raises(ULogError, match="before the first sample"):
        w.add_topic("u", [("float", "x")])
    w.close()


def test_ulog_flight_logger_one_file_per_flight_in_ned(tmp_path: Path) -> None:
    sim = Simulator(VehicleModel.default(), seed=3)
    store = LogStore(tmp_path)
    logger = FlightLogger(store, [("sys_name", "VoliroX SIL")], sim.params.as_dict, sim.model)
    assert sim.arm().accepted
    assert sim.takeoff(1.0).accepted
    logger.start(sim.snapshot().boot_time_us)
    assert store.entries() == []  # the file being written is not listed
    while sim.time_s < 4.0:
        sim.step_control_period()
        snap = sim.snapshot()
        if logger.due(snap.time_s):
            logger.sample(snap)
    logger.close()
    [entry] = store.entries()
    assert entry.id == 0 and entry.size_bytes == entry.path.stat().st_size
    u = ULog(str(entry.path))
    assert not u.file_corruption
    pos = u.get_dataset("vehicle_local_position").data
    # Climbing to 1 m above the take-off point: NED z goes negative.
    assert pos["z"][-1] == pytest.approx(-1.0, abs=0.1)
    tilt = u.get_dataset("tilt_angles").data
    assert "measured_rad[5]" in tilt and "commanded_rad[0]" in tilt
    rotors = u.get_dataset("rotor_outputs").data
    assert float(np.mean(rotors["thrust_n[0]"][-10:])) > 0.0
    assert u.initial_parameters["VX_KP"] == pytest.approx(sim.params.get("VX_KP"))
    assert store.erase() == 1
    assert store.entries() == []
