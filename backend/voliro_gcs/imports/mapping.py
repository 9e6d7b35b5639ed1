"""The ULog mapping file: which uORB topic and field feeds which quantity (px4_mapping.toml).

Every quantity the import knows is in ``QUANTITIES`` with its width (values per sample; the
rotor and tilt widths are maxima, a source may give fewer). A mapping lists, per quantity,
candidate sources; the first whose topic the log has is used (``Mapping.pick``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

DEFAULT_MAPPING = Path(__file__).with_name("px4_mapping.toml")

# quantity -> most values per sample (the recording's topic widths, recorder.schemas)
QUANTITIES: dict[str, int] = {
    "position_ned": 3, "velocity_ned": 3, "attitude_wxyz": 4, "angular_velocity_frd": 3,
    "setpoint_position_ned": 3, "setpoint_attitude_wxyz": 4,
    "battery_voltage_v": 1, "battery_current_a": 1, "battery_remaining": 1,
    "battery_energy_used_j": 1,
    "rotor_rpm": 12, "rotor_voltage_v": 12, "rotor_current_a": 12, "rotor_power_w": 12,
    "rotor_output": 12,
    "tilt_meas_rad": 6, "tilt_cmd_rad": 6,
    "wrench_desired_frd": 6, "wrench_achieved_frd": 6,
    "armed": 1, "landed": 1, "nav_state": 1,
}  # fmt: skip
# Quantities that need all their values (a pose, quaternion or wrench is not partial).
EXACT_WIDTH = {
    "position_ned", "velocity_ned", "attitude_wxyz", "angular_velocity_frd",
    "setpoint_position_ned", "setpoint_attitude_wxyz", "wrench_desired_frd",
    "wrench_achieved_frd",
}  # fmt: skip


_SOURCE_KEYS = {"topic", "fields", "count", "instance", "scale", "equals", "unknown"}


class MappingError(ValueError):
    """The mapping file is not valid (names the file, quantity and problem)."""


@dataclass(frozen=True)
class Source:
    """One candidate source of a quantity."""

    topic: str
    fields: tuple[str, ...]
    instance: int = 0
    scale: float = 1.0
    equals: float | None = None
    unknown: float | None = None  # the value that means "not reported" (PX4's -1)


@dataclass(frozen=True)
class Mapping:
    path: Path
    sources: dict[str, tuple[Source, ...]]

    def topics(self) -> list[str]:
        """Every topic a source names (pyulog parses only these)."""
        return sorted({s.topic for group in self.sources.values() for s in group})

    def pick(self, quantity: str, has: Any) -> Source | None:
        """The first source of ``quantity`` for which ``has(topic, instance)``."""
        for source in self.sources.get(quantity, ()):
            if has(source.topic, source.instance):
                return source
        return None


def _source(where: str, raw: Any, width: int, exact: bool) -> Source:
    if not isinstance(raw, dict):
        raise MappingError(f"{where}: a source is a table with topic and fields")
    keys = sorted(set(raw) - _SOURCE_KEYS)
    if keys:
        raise MappingError(f"{where}: unknown key {keys[0]!r}")
    topic, fields = raw.get("topic"), raw.get("fields")
    if not isinstance(topic, str) or not topic:
        raise MappingError(f"{where}: 'topic' must be a topic name")
    if isinstance(fields, str):
        count = raw.get("count")
        if "{i}" not in fields or not isinstance(count, int) or count < 1:
            raise MappingError(f"{where}: a single 'fields' name needs '{{i}}' and a 'count' >= 1")
        names = tuple(fields.replace("{i}", str(i)) for i in range(count))
    elif isinstance(fields, list) and fields and all(isinstance(f, str) for f in fields):
        names = tuple(fields)
    else:
        raise MappingError(f"{where}: 'fields' must be a list of field names or a '{{i}}' name")
    if len(names) > width or (exact and len(names) != width):
        need = f"exactly {width}" if exact else f"at most {width}"
        raise MappingError(f"{where}: {len(names)} fields, the quantity takes {need}")
    scale, equals, instance = raw.get("scale", 1.0), raw.get("equals"), raw.get("instance", 0)
    if not isinstance(scale, int | float) or isinstance(scale, bool):
        raise MappingError(f"{where}: 'scale' must be a number")
    if equals is not None and (not isinstance(equals, int | float) or isinstance(equals, bool)):
        raise MappingError(f"{where}: 'equals' must be a number")
    unknown = raw.get("unknown")
    if unknown is not None and (not isinstance(unknown, int | float) or isinstance(unknown, bool)):
        raise MappingError(f"{where}: 'unknown' must be a number")
    if not isinstance(instance, int) or instance < 0:
        raise MappingError(f"{where}: 'instance' must be an integer >= 0")
    return Source(
        topic,
        names,
        instance,
        float(scale),
        None if equals is None else float(equals),
        None if unknown is None else float(unknown),
    )


def load_mapping(path: Path | None = None) -> Mapping:
    """The mapping at ``path`` (the PX4 default without one); MappingError when invalid."""
    path = DEFAULT_MAPPING if path is None else Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise MappingError(f"{path}: {exc}") from exc
    sources: dict[str, tuple[Source, ...]] = {}
    for quantity, group in raw.items():
        if quantity not in QUANTITIES:
            known = ", ".join(QUANTITIES)
            raise MappingError(f"{path}: unknown quantity {quantity!r}; known: {known}")
        if not isinstance(group, list):
            raise MappingError(f"{path}: {quantity}: write each source as [[{quantity}]]")
        exact = quantity in EXACT_WIDTH
        sources[quantity] = tuple(
            _source(f"{path}: {quantity}", s, QUANTITIES[quantity], exact) for s in group
        )
    return Mapping(path, sources)
