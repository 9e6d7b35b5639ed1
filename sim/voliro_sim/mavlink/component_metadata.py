"""Component metadata as PX4 serves it: the parameter metadata file (``parameters.json.xz``,
MAVLink's parameter.schema.json, written as PX4's ``px4params/jsonout.py`` writes it) and the
general metadata file pointing at it (``component_general.json.xz``, general.schema.json, as
PX4's ``generate_component_general.py``), both xz-compressed in ``<fs_root>/etc/extras/``,
which the MAVLink FTP server serves as PX4's ``/etc/extras``. COMPONENT_METADATA (397), asked
for with MAV_CMD_REQUEST_MESSAGE, gives the general file's ``mftp://`` URI and CRC.

CRCs as PX4 computes them (MAVLink's CRC32, voliro_core.mavlink.crc): the general file lists
the CRC of the compressed parameter file it points at; COMPONENT_METADATA.file_crc is the CRC
of the general file's uncompressed JSON (PX4's checksums.h comes from component_general.json).
"""

from __future__ import annotations

import json
import lzma
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from voliro_core.mavlink.crc import mavlink_crc32

from voliro_sim.flight.param_spec import ParamSpec
from voliro_sim.flight.px4_params import group_of

# PX4 compresses with xz preset 9; its 64 MiB dictionary (some 670 MiB to compress) buys
# nothing on files this small, so the same preset with a 1 MiB dictionary (any xz reads it).
_XZ_FILTERS = [{"id": lzma.FILTER_LZMA2, "preset": 9, "dict_size": 1 << 20}]
COMP_METADATA_TYPE_GENERAL = 0
COMP_METADATA_TYPE_PARAMETER = 1
EXTRAS_DIR = Path("etc") / "extras"  # PX4's /etc/extras below the simulator's fs root
GENERAL_FILE = "component_general.json.xz"
PARAMETER_FILE = "parameters.json.xz"
GENERAL_URI = f"mftp://etc/extras/{GENERAL_FILE}"  # PX4's streams/COMPONENT_METADATA.hpp
PARAMETER_URI = f"mftp://etc/extras/{PARAMETER_FILE}"
# PX4's parameters.json translation block (px4params/jsonout.py), copied so that translation
# tools that read PX4's files read ours.
_TRANSLATION: dict[str, Any] = {
    "items": {
        "parameters": {
            "list": {
                "key": "name",
                "translate": ["shortDesc", "longDesc"],
                "translate-global": ["category", "group"],
                "items": {
                    "bitmask": {"list": {"key": "index", "translate": ["description"]}},
                    "values": {"list": {"key": "value", "translate": ["description"]}},
                },
            }
        }
    }
}


@dataclass(frozen=True)
class ComponentMetadata:
    """The written files and what COMPONENT_METADATA reports about them."""

    general_path: Path
    parameters_path: Path
    general_crc: int  # of component_general.json, uncompressed (COMPONENT_METADATA.file_crc)
    parameters_crc: int  # of parameters.json.xz (the general file's fileCrc)
    uri: str = GENERAL_URI


def parameter_metadata(specs: Iterable[ParamSpec]) -> dict[str, Any]:
    """The parameter metadata document (PX4's parameters.json) for ``specs``."""
    return {
        "version": 1,  # PX4's jsonout.py
        "parameters": [_param_entry(s) for s in specs],
        "translation": _TRANSLATION,
    }


def _param_entry(s: ParamSpec) -> dict[str, Any]:
    integer = s.type == "int32"

    def typed(v: float | int) -> float | int:
        return int(v) if integer else float(v)

    entry: dict[str, Any] = {
        "name": s.name,
        "type": "Int32" if integer else "Float",
        "default": typed(s.default),
        "group": group_of(s),
        "category": "Standard",
        "shortDesc": s.description,
        "min": typed(s.min),
        "max": typed(s.max),
    }
    long_desc = _long_desc(s)
    if long_desc:
        entry["longDesc"] = long_desc
    if s.unit:
        entry["units"] = s.unit
    if s.decimals is not None:
        entry["decimalPlaces"] = int(s.decimals)
    if s.increment is not None:
        entry["increment"] = typed(s.increment)
    if s.reboot_required:
        entry["rebootRequired"] = True
    if s.values:
        entry["values"] = [{"value": typed(v), "description": d} for v, d in s.values]
    if s.bitmask:
        entry["bitmask"] = [{"index": i, "description": d} for i, d in s.bitmask]
    return entry


def _long_desc(s: ParamSpec) -> str:
    """PX4's long description, plus what the simulator does with the value."""
    notes = []
    if s.differs:
        notes.append(s.differs)
    if s.read_only:
        notes.append("Read-only in the simulator.")
    elif not s.acted_on:
        notes.append("Stored and reported; the simulator does not act on it.")
    text = s.long_desc
    if notes:
        text = (text + "\n\n" if text else "") + "Simulator: " + " ".join(notes)
    return text


def general_metadata(parameters_crc: int) -> dict[str, Any]:
    """The general metadata document (PX4's component_general.json)."""
    return {
        "version": 1,
        "metadataTypes": [
            {"type": COMP_METADATA_TYPE_PARAMETER, "uri": PARAMETER_URI, "fileCrc": parameters_crc}
        ],
    }


def write_component_metadata(fs_root: Path, specs: Iterable[ParamSpec]) -> ComponentMetadata:
    """Write ``parameters.json.xz`` and ``component_general.json.xz`` into
    ``<fs_root>/etc/extras/`` (created if missing); what COMPONENT_METADATA reports."""
    extras = fs_root / EXTRAS_DIR
    extras.mkdir(parents=True, exist_ok=True)
    params_json = json.dumps(parameter_metadata(specs), sort_keys=True).encode()  # as jsonout.py
    params_xz = _xz(params_json)
    parameters_path = extras / PARAMETER_FILE
    _write_atomic(parameters_path, params_xz)
    parameters_crc = mavlink_crc32(params_xz)
    general_json = json.dumps(general_metadata(parameters_crc)).encode()
    general_path = extras / GENERAL_FILE
    _write_atomic(general_path, _xz(general_json))
    return ComponentMetadata(
        general_path, parameters_path, mavlink_crc32(general_json), parameters_crc
    )


def _xz(data: bytes) -> bytes:
    return lzma.compress(data, format=lzma.FORMAT_XZ, filters=_XZ_FILTERS)


def _write_atomic(path: Path, data: bytes) -> None:
    # A reader (the FTP server, a second simulator on the same root) never sees half a file.
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    tmp.replace(path)
