"""The endpoint's parameter protocol over UDP: PARAM_REQUEST_LIST / READ / SET, int32 values
bytewise, refusals with their reason, unknown names.
"""

from __future__ import annotations

import math
from typing import Any

import pytest
from mavlink_vehicle import WAIT_S, Client, Vehicle
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.mavlink.params import (
    MAV_PARAM_TYPE_INT32,
    decode_param_value,
    encode_param_value,
)


# --------------------------------------------------------------------- parameters
def _param_value(c: Client, name: str) -> Any:
    return c.wait(lambda m: m.get_type() == "PARAM_VALUE" and m.param_id == name)


def _as_int(value: float) -> int:
    return int(decode_param_value(value, MAV_PARAM_TYPE_INT32))


def test_mavlink_param_list_read_by_name_and_index(vehicle: Vehicle) -> None:
    c = vehicle.gcs
    names = vehicle.sim.params.names()
    c.send(c.mav.param_request_list_encode(1, 1))
    got: dict[str, Any] = {}
    for m in c.messages(2 * WAIT_S):  # the whole list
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
    encoded = encode_param_value(4, MAV_PARAM_TYPE_INT32)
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
