"""The endpoint's onboard logs over UDP: a flight logged as ULog, listed, downloaded as
QGroundControl and MAVSDK do (with re-requests), ended early, erased.
"""

from __future__ import annotations

import re
import time
from pathlib import Path
from typing import Any

from mavlink_vehicle import Client, Vehicle, take_off
from pyulog import ULog
from voliro_core.mavlink.dialect import voliro as mavlink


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
    take_off(vehicle, 0.5)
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
    # PX4's layout: <log root>/<YYYY-MM-DD>/<HH_MM_SS>.ulg
    [path] = list(vehicle.log_dir.glob("*/*.ulg"))
    assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", path.parent.name)
    assert re.fullmatch(r"\d{2}_\d{2}_\d{2}(_\d+)?\.ulg", path.name)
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
    # PX4's logger writes sys_name "PX4"; ver_hw names the board, here the simulator.
    assert u.msg_info_dict["sys_name"] == "PX4"
    assert u.msg_info_dict["ver_hw"] == "VOLIRO_SIM"
    assert "VX_KP" in u.initial_parameters
    assert any("Armed" in m.message for m in u.logged_messages)
    # Reading past the end answers with an empty chunk.
    # (The answer to this request, by its offset: chunks of a re-requested gap sent before
    # LOG_REQUEST_END may still be arriving.)
    past = entry.size + 900
    c.send(c.mav.log_request_data_encode(1, 1, 0, past, 90))
    assert c.wait(lambda m: m.get_type() == "LOG_DATA" and m.ofs == past).count == 0
    c.send(c.mav.log_erase_encode(1, 1))
    c.wait(lambda m: m.get_type() == "STATUSTEXT" and "erased 1" in m.text)
    [after] = _log_entries(c)
    assert after.num_logs == 0


def test_mavlink_log_request_unknown_id_statustext(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    c.drain()
    c.send(c.mav.log_request_data_encode(1, 1, 7, 0, 90))
    assert "log 7" in c.statustexts(1.5)


def test_mavlink_log_request_end_stops_transfer_and_erase_refused_armed(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    big = vehicle.log_dir / "2026-01-01" / "00_00_00.ulg"
    big.parent.mkdir(parents=True, exist_ok=True)
    big.write_bytes(bytes(2_000_000))  # ~1 s at 2 MB/s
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
    assert big.exists()
