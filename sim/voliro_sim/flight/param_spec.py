"""ParamSpec: one parameter's definition (type, default, range, unit) and its metadata as
PX4's parameter metadata carries it (group, long description, enum values, bitmask bits,
reboot_required), for the ParameterStore and the component metadata file."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

ParamType = Literal["float", "int32"]
# int32 / float limits where PX4 gives none (the type's range, as the metadata schema says).
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
FLOAT_MAX = 3.4028234663852886e38


@dataclass(frozen=True)
class ParamSpec:
    name: str
    type: ParamType
    default: float | int
    min: float
    max: float
    unit: str
    description: str  # PX4's shortDesc
    read_only: bool = False
    # Metadata as PX4 publishes it (parameters.json); empty/None: not given.
    group: str = ""  # "" -> px4_params.group_of derives it from the name's prefix
    long_desc: str = ""
    decimals: int | None = None
    increment: float | None = None
    values: tuple[tuple[int, str], ...] = ()  # enum: (value, description)
    bitmask: tuple[tuple[int, str], ...] = ()  # (bit index, description)
    reboot_required: bool = False
    # True: the flight software or endpoint acts on the value; False: stored and reported only.
    acted_on: bool = True
    px4_default: float | int | None = None  # PX4's own default where ours differs
    source: str = ""  # PX4 source file of the definition ("" for ours)
    differs: str = ""  # why this differs from PX4's definition
