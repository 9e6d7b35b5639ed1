"""Component metadata as PX4 serves it: parameters.json.xz and component_general.json.xz in
<fs_root>/etc/extras, valid against MAVLink's official JSON schemas (vendored in
tests/sim/data/component_metadata), and COMPONENT_METADATA (397) answered to
MAV_CMD_REQUEST_MESSAGE with PX4's mftp:// URI and CRC. The FTP download of the files is
tested with the MAVLink FTP server."""

from __future__ import annotations

import json
import lzma
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from mavlink_vehicle import Vehicle, running_vehicle
from voliro_core.mavlink.crc import mavlink_crc32
from voliro_core.mavlink.dialect import voliro as mavlink
from voliro_core.model import VehicleModel
from voliro_sim.flight import ParameterStore
from voliro_sim.mavlink.component_metadata import (
    GENERAL_URI,
    PARAMETER_URI,
    write_component_metadata,
)

SCHEMAS = Path(__file__).parent / "data" / "component_metadata"


def _schema(name: str) -> Any:
    return json.loads((SCHEMAS / name).read_text())


def _read_xz_json(path: Path) -> Any:
    return json.loads(lzma.decompress(path.read_bytes()))


def test_component_metadata_files_valid_against_mavlink_schemas(tmp_path: Path) -> None:
    store = ParameterStore(VehicleModel.default())
    meta = write_component_metadata(tmp_path, store.specs())
    assert meta.general_path == tmp_path / "etc" / "extras" / "component_general.json.xz"
    assert meta.parameters_path == tmp_path / "etc" / "extras" / "parameters.json.xz"

    general = _read_xz_json(meta.general_path)
    jsonschema.validate(general, _schema("general.schema.json"))
    [entry] = general["metadataTypes"]
    assert entry["type"] == 1  # COMP_METADATA_TYPE_PARAMETER
    assert entry["uri"] == PARAMETER_URI
    # PX4's CRCs: the parameter file's as compressed, the general file's as plain JSON.
    assert entry["fileCrc"] == mavlink_crc32(meta.parameters_path.read_bytes())
    general_json = lzma.decompress(meta.general_path.read_bytes())
    assert meta.general_crc == mavlink_crc32(general_json)

    params = _read_xz_json(meta.parameters_path)
    # PX4's generator (px4params/jsonout.py) writes version 1, which QGroundControl reads;
    # the schema has since raised its minimum to 2. Every other rule of the schema holds.
    assert params["version"] == 1
    jsonschema.validate({**params, "version": 2}, _schema("parameter.schema.json"))
    by_name = {p["name"]: p for p in params["parameters"]}
    assert list(by_name) == store.names()
    for name in store.names():
        spec, p = store.spec(name), by_name[name]
        assert p["type"] == ("Int32" if spec.type == "int32" else "Float"), name
        assert p["default"] == spec.default and p["min"] <= p["default"] <= p["max"], name
        assert p["group"] and p["shortDesc"], name
    mav_type = by_name["MAV_TYPE"]
    assert mav_type["default"] == mavlink.MAV_TYPE_DODECAROTOR
    assert {"value": 29, "description": "Dodecarotor"} in mav_type["values"]
    assert by_name["BAT1_N_CELLS"]["default"] == VehicleModel.default().params.battery.cells_series
    assert by_name["BAT1_V_CHARGED"]["units"] == "V"
    assert by_name["BAT1_V_CHARGED"]["rebootRequired"] is True
    assert by_name["SDLOG_PROFILE"]["bitmask"][0] == {
        "index": 0,
        "description": "Default set (general log analysis)",
    }
    assert by_name["COM_ARM_MIS_REQ"]["values"] == [
        {"value": 0, "description": "Disabled"},
        {"value": 1, "description": "Enabled"},
    ]
    assert "not act on it" in by_name["NAV_DLL_ACT"]["longDesc"]
    assert by_name["VX_KP"]["group"] == "VoliroX"
    assert by_name["COM_OF_LOSS_T"]["group"] == "Commander"


@pytest.fixture
def vehicle_with_fs(tmp_path: Path) -> Any:
    with running_vehicle(tmp_path, fs_root=tmp_path / "fs") as v:
        yield v


def test_component_metadata_request_message_gives_px4_uri_and_crc(
    vehicle_with_fs: Vehicle, tmp_path: Path
) -> None:
    c = vehicle_with_fs.gcs
    ack, texts = c.command(
        mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_COMPONENT_METADATA
    )
    assert ack.result == mavlink.MAV_RESULT_ACCEPTED, texts
    m = c.wait_type("COMPONENT_METADATA")
    assert m.uri == GENERAL_URI == "mftp://etc/extras/component_general.json.xz"
    general_xz = tmp_path / "fs" / "etc" / "extras" / "component_general.json.xz"
    assert m.file_crc == mavlink_crc32(lzma.decompress(general_xz.read_bytes()))
    assert m.file_crc == vehicle_with_fs.endpoint.component_metadata.general_crc  # type: ignore[union-attr]


def test_component_metadata_without_fs_root_unsupported(tmp_path: Path) -> None:
    with running_vehicle(tmp_path, fs_root=None) as vehicle:
        ack, _ = vehicle.gcs.command(
            mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_COMPONENT_METADATA
        )
    assert ack.result == mavlink.MAV_RESULT_UNSUPPORTED
