"""Parameter metadata in PX4's format (MAVLink's ``component_metadata/parameter.schema.json``,
as PX4's ``px4params/jsonout.py`` writes parameters.json): checked into typed entries, and
the bundled definitions for vehicles that offer none.

The bundled file, ``px4_parameters.json`` beside this module, is generated from the
simulator's definitions by ``backend/tools/generate_param_metadata.py`` (a test keeps it
fresh); the ground station reads it as data and never imports the simulator.
"""

from __future__ import annotations

import json
from functools import cache
from importlib import resources
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

BUNDLED_FILE = "px4_parameters.json"
# The schema's type names; everything that is not Float/Double is an integer.
PX4_TYPES = (
    "Uint8", "Int8", "Uint16", "Int16", "Uint32", "Int32", "Uint64", "Int64", "Float", "Double",
)  # fmt: skip


class MetadataSchemaError(ValueError):
    """A parameter metadata document is not in PX4's format (the bad entry named)."""


class ParamEnumValue(BaseModel):
    value: float | int
    description: str


class ParamBit(BaseModel):
    index: int = Field(ge=0, le=63)
    description: str


class ParamMeta(BaseModel):
    """One parameter's metadata (the schema's fields the editor uses)."""

    model_config = ConfigDict(extra="ignore")  # category, increment, translation helpers, ...
    name: str = Field(min_length=1, max_length=16)
    type: Literal[PX4_TYPES]  # type: ignore[valid-type]
    shortDesc: str = ""
    longDesc: str = ""
    units: str = ""
    min: float | int | None = None
    max: float | int | None = None
    default: float | int | None = None
    group: str = "Other"  # the schema's default group
    decimalPlaces: int | None = Field(default=None, ge=0, le=15)
    rebootRequired: bool = False
    values: list[ParamEnumValue] = []
    bitmask: list[ParamBit] = []


class ParamMetadata(BaseModel):
    """The metadata the editor shows and where it came from."""

    source: Literal["vehicle", "bundled"]
    uri: str | None = None  # the parameter file's mftp:// URI (vehicle) or None
    crc: int | None = None  # its CRC as the general metadata lists it
    fallback_reason: str | None = None  # why the vehicle's was not used (bundled only)
    parameters: list[ParamMeta]


def parse_parameter_document(doc: dict[str, Any], where: str) -> list[ParamMeta]:
    """The document's parameters, each checked; MetadataSchemaError naming the first bad entry."""
    params = doc.get("parameters")
    if not isinstance(params, list):
        raise MetadataSchemaError(f"{where}: no 'parameters' list (PX4's parameters.json format)")
    out: list[ParamMeta] = []
    for i, entry in enumerate(params):
        try:
            meta = ParamMeta.model_validate(entry)
        except ValidationError as exc:
            first = exc.errors()[0]
            field = ".".join(str(p) for p in first["loc"]) or "entry"
            name = entry.get("name") if isinstance(entry, dict) else None
            raise MetadataSchemaError(
                f"{where}: parameter {i} ({name or 'no name'}): {field}: {first['msg']}"
            ) from None
        out.append(meta)
    return out


@cache
def bundled_parameters() -> tuple[ParamMeta, ...]:
    """The bundled definitions (PX4's standard parameters and the VoliroX ones)."""
    text = resources.files("voliro_gcs.params").joinpath(BUNDLED_FILE).read_text()
    return tuple(parse_parameter_document(json.loads(text), BUNDLED_FILE))


def bundled(reason: str) -> ParamMetadata:
    """The bundled definitions, with why the vehicle's were not used."""
    params = list(bundled_parameters())
    return ParamMetadata(source="bundled", fallback_reason=reason, parameters=params)
