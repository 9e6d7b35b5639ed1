"""QGroundControl's parameter file (``.params``), as its ParameterManager writes and reads it.

Written: ``# Onboard parameters for Vehicle N``, ``#``, optional ``# Stack: ...`` lines,
``#``, ``# Vehicle-Id Component-Id Name Value Type``, then one tab-separated line per
parameter: system id, component id, name, value, MAV_PARAM_TYPE (6 INT32, 9 REAL32). QGC
writes a float at full precision with 18 decimals (``0.300000011920928955``, the float32's
exact double) and an integer plainly. Read: comment and blank lines skipped, five fields per
line; anything else is an error naming the line (QGC skips such lines; a file we apply to a
vehicle should not be half-read).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Iterable
from dataclasses import dataclass

MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9
# The integer and float MAV_PARAM_TYPEs a file may carry (MAVLink's MAV_PARAM_TYPE enum).
INT_TYPES = {
    1: "UINT8", 2: "INT8", 3: "UINT16", 4: "INT16",
    5: "UINT32", 6: "INT32", 7: "UINT64", 8: "INT64",
}  # fmt: skip
FLOAT_TYPES = {9: "REAL32", 10: "REAL64"}
HEADER_COLUMNS = "# Vehicle-Id Component-Id Name Value Type"


class ParamsFileError(ValueError):
    """A line of a .params file is not in QGroundControl's format (the line is named)."""


@dataclass(frozen=True)
class FileParam:
    line: int  # 1-based line number in the file
    system_id: int
    component_id: int
    name: str
    value: float | int
    param_type: int  # MAV_PARAM_TYPE


def _f32(value: float) -> float:
    f: float = struct.unpack("<f", struct.pack("<f", value))[0]
    return f


def format_value(value: float | int, param_type: int) -> str:
    """The value as QGC writes it: integers plainly, floats with 18 decimals."""
    if param_type in INT_TYPES:
        return str(int(value))
    return f"{_f32(float(value)) if param_type == MAV_PARAM_TYPE_REAL32 else float(value):.18f}"


def serialise(
    params: Iterable[tuple[str, float | int, int]], *, system_id: int, component_id: int,
    stack: str = "PX4 Pro",
) -> str:  # fmt: skip
    """The file text for ``(name, value, MAV_PARAM_TYPE)`` rows, sorted by name as QGC."""
    lines = [
        f"# Onboard parameters for Vehicle {system_id}",
        "#",
        f"# Stack: {stack}",
        "#",
        HEADER_COLUMNS,
    ]
    for name, value, ptype in sorted(params, key=lambda p: p[0]):
        lines.append(f"{system_id}\t{component_id}\t{name}\t{format_value(value, ptype)}\t{ptype}")
    return "\n".join(lines) + "\n"


def parse(text: str) -> list[FileParam]:
    """The file's parameters; ParamsFileError naming the first malformed line."""
    out: list[FileParam] = []
    seen: dict[str, int] = {}
    for no, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        fields = line.split("\t")
        if len(fields) != 5:
            raise ParamsFileError(
                f"line {no}: {len(fields)} tab-separated fields, QGroundControl's format has 5 "
                f"(Vehicle-Id, Component-Id, Name, Value, Type): {_show(raw)}"
            )
        sys_s, comp_s, name, value_s, type_s = (f.strip() for f in fields)
        try:
            system_id, component_id, ptype = int(sys_s), int(comp_s), int(type_s)
        except ValueError:
            raise ParamsFileError(
                f"line {no}: Vehicle-Id, Component-Id and Type must be integers: {_show(raw)}"
            ) from None
        if not name or len(name) > 16 or not name.isascii() or not name.isprintable():
            raise ParamsFileError(
                f"line {no}: parameter name {name!r} is not 1..16 ASCII characters"
            )
        if ptype not in INT_TYPES and ptype not in FLOAT_TYPES:
            raise ParamsFileError(f"line {no}: {name}: type {ptype} is not a MAV_PARAM_TYPE")
        value = _value(value_s, ptype, name, no)
        if name in seen:
            raise ParamsFileError(f"line {no}: {name} is already set on line {seen[name]}")
        seen[name] = no
        out.append(FileParam(no, system_id, component_id, name, value, ptype))
    return out


def _value(text: str, ptype: int, name: str, no: int) -> float | int:
    try:
        v = float(text)
    except ValueError:
        raise ParamsFileError(f"line {no}: {name}: value {text!r} is not a number") from None
    if not math.isfinite(v):
        raise ParamsFileError(f"line {no}: {name}: value {text!r} is not finite")
    if ptype in INT_TYPES:
        if not v.is_integer():
            raise ParamsFileError(
                f"line {no}: {name}: value {text!r} is not an integer ({INT_TYPES[ptype]})"
            )
        return int(v)
    return v


def _show(raw: str) -> str:
    return repr(raw if len(raw) <= 80 else raw[:79] + "\u2026")
