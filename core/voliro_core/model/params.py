"""Typed vehicle parameters and the TOML loader that validates them.

Every physical number of the vehicle lives in one TOML file (the VoliroX default is
``core/voliro_core/config/voliro_x.toml``, where each value cites its source). This module only
declares the shape, unit and admissible range of each key and rejects anything else with a
message naming the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, TypeVar

DEFAULT_CONFIG_PATH = Path(__file__).resolve().parent.parent / "config" / "voliro_x.toml"


class ConfigError(ValueError):
    """A vehicle config value is missing, mistyped, non-finite or out of range."""


def _spec(lo: float, hi: float, length: int = 0, integer: bool = False) -> Any:
    """Field metadata: admissible closed range, list length (0 = scalar), integer-only."""
    return field(metadata={"lo": lo, "hi": hi, "length": length, "integer": integer})


def _choice(*options: str) -> Any:
    """Field metadata of a string key that must be one of options (the first is the default
    for code that builds the dataclass directly; the TOML must still name it)."""
    return field(default=options[0], metadata={"choices": options})


@dataclass(frozen=True)
class GeometryParams:
    arm_angles_deg: tuple[float, ...] = _spec(-360.0, 360.0, length=6)
    arm_length_m: float = _spec(0.05, 2.0)
    spin_directions: tuple[int, ...] = _spec(-1, 1, length=12, integer=True)
    coaxial_spacing_m: float = _spec(0.0, 0.5)


@dataclass(frozen=True)
class MassParams:
    mass_kg: float = _spec(0.1, 100.0)
    inertia_diag_kg_m2: tuple[float, ...] = _spec(1e-5, 100.0, length=3)
    com_offset_m: tuple[float, ...] = _spec(-0.5, 0.5, length=3)
    gravity_m_s2: float = _spec(0.0, 30.0)


@dataclass(frozen=True)
class RotorParams:
    thrust_coef_n_s2: float = _spec(1e-9, 1e-2)
    drag_ratio_m: float = _spec(0.0, 0.2)
    max_thrust_n: float = _spec(0.1, 500.0)
    coaxial_pair_max_thrust_n: float = _spec(0.1, 1000.0)
    limit_fraction: float = _spec(0.05, 1.0)
    time_constant_up_s: float = _spec(0.0, 1.0)
    time_constant_down_s: float = _spec(0.0, 1.0)
    propeller_diameter_m: float = _spec(0.01, 2.0)
    rotor_inertia_kg_m2: float = _spec(0.0, 1.0)


@dataclass(frozen=True)
class TiltParams:
    rate_limit_rad_s: float = _spec(0.01, 100.0)
    servo_bandwidth_rad_s: float = _spec(0.1, 1000.0)
    servo_max_speed_rad_s: float = _spec(0.01, 100.0)
    arm_inertia_kg_m2: float = _spec(0.0, 1.0)
    cable_limit_deg: float = _spec(180.0, 36000.0)


@dataclass(frozen=True)
class BatteryParams:
    cells_series: int = _spec(1, 24, integer=True)
    packs_parallel: int = _spec(1, 16, integer=True)
    capacity_mah_per_pack: float = _spec(10.0, 1e6)
    cell_full_v: float = _spec(1.0, 5.0)
    cell_empty_v: float = _spec(1.0, 5.0)
    pack_resistance_ohm: float = _spec(0.0, 10.0)
    low_fraction: float = _spec(0.0, 1.0)
    critical_fraction: float = _spec(0.0, 1.0)


@dataclass(frozen=True)
class PowerParams:
    air_density_kg_m3: float = _spec(0.1, 5.0)
    figure_of_merit: float = _spec(0.05, 1.0)
    motor_esc_efficiency: float = _spec(0.05, 1.0)
    idle_power_w: float = _spec(0.0, 1000.0)


@dataclass(frozen=True)
class SingularityParams:
    phi_0_deg: float = _spec(0.0, 90.0)
    phi_d_deg: float = _spec(0.0, 90.0)
    phi_t_deg: float = _spec(0.0, 90.0)
    c_t_deg: float = _spec(0.0, 90.0)
    omega_u_rad_s: float = _spec(0.0, 100.0)


@dataclass(frozen=True)
class AllocationParams:
    dls_damping_fraction: float = _spec(0.0, 10.0)


@dataclass(frozen=True)
class ControllerParams:
    k_p: float = _spec(0.0, 1e4)
    k_v: float = _spec(0.0, 1e4)
    k_R: float = _spec(0.0, 1e5)
    k_omega: float = _spec(0.0, 1e4)
    # "off": F_d = m R^T (...) (rigid-body physics); "paper": + m omega x R^T xdot as printed.
    coriolis: str = _choice("off", "paper")


@dataclass(frozen=True)
class VehicleParams:
    """All vehicle parameters, one dataclass per TOML table."""

    geometry: GeometryParams
    mass: MassParams
    rotor: RotorParams
    tilt: TiltParams
    battery: BatteryParams
    power: PowerParams
    singularity: SingularityParams
    allocation: AllocationParams
    controller: ControllerParams

    @classmethod
    def from_file(cls, path: str | Path) -> VehicleParams:
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"cannot read vehicle config {path}: {exc.strerror}") from exc
        return cls.from_toml(text, source=str(path))

    @classmethod
    def from_toml(cls, text: str, source: str = "<string>") -> VehicleParams:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{source}: not valid TOML: {exc}") from exc
        return cls.from_dict(data, source=source)

    @classmethod
    def from_dict(cls, data: dict[str, Any], source: str = "<dict>") -> VehicleParams:
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"{source}: unknown table [{unknown[0]}]")
        tables: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in data:
                raise ConfigError(f"{source}: missing table [{f.name}]")
            if not isinstance(data[f.name], dict):
                raise ConfigError(f"{source}: [{f.name}] must be a table")
            table_type = _TABLE_TYPES[f.name]
            tables[f.name] = _load_table(table_type, data[f.name], f.name, source)
        params = cls(**tables)
        _check_cross_field(params, source)
        return params

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Plain-data view (lists for tuples), e.g. for recording as flight metadata."""
        out: dict[str, dict[str, Any]] = {}
        for f in fields(self):
            table = getattr(self, f.name)
            out[f.name] = {
                g.name: list(v) if isinstance(v := getattr(table, g.name), tuple) else v
                for g in fields(table)
            }
        return out


_TABLE_TYPES: dict[str, type] = {
    "geometry": GeometryParams,
    "mass": MassParams,
    "rotor": RotorParams,
    "tilt": TiltParams,
    "battery": BatteryParams,
    "power": PowerParams,
    "singularity": SingularityParams,
    "allocation": AllocationParams,
    "controller": ControllerParams,
}

T = TypeVar("T")


def _load_table(table_type: type[T], raw: dict[str, Any], table: str, source: str) -> T:
    names = {f.name for f in fields(table_type)}  # type: ignore[arg-type]
    unknown = sorted(set(raw) - names)
    if unknown:
        raise ConfigError(f"{source}: unknown key {table}.{unknown[0]}")
    values: dict[str, Any] = {}
    for f in fields(table_type):  # type: ignore[arg-type]
        key = f"{table}.{f.name}"
        if f.name not in raw:
            raise ConfigError(f"{source}: missing key {key}")
        values[f.name] = _check_value(raw[f.name], f.metadata, key, source)
    return table_type(**values)


def _check_value(value: Any, meta: Any, key: str, source: str) -> Any:
    if "choices" in meta:
        if value not in meta["choices"]:
            raise ConfigError(f"{source}: {key} must be one of {list(meta['choices'])}, "
                              f"got {value!r}")
        return value
    length: int = meta["length"]
    if length:
        if not isinstance(value, list):
            raise ConfigError(f"{source}: {key} must be a list of {length} numbers")
        if len(value) != length:
            raise ConfigError(f"{source}: {key} must have {length} entries, has {len(value)}")
        return tuple(_check_scalar(v, meta, f"{key}[{i}]", source) for i, v in enumerate(value))
    return _check_scalar(value, meta, key, source)


def _check_scalar(value: Any, meta: Any, key: str, source: str) -> float | int:
    integer: bool = meta["integer"]
    if isinstance(value, bool) or not isinstance(value, int | float):
        kind = "an integer" if integer else "a number"
        raise ConfigError(f"{source}: {key} must be {kind}, got {type(value).__name__}")
    if integer and not isinstance(value, int):
        raise ConfigError(f"{source}: {key} must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise ConfigError(f"{source}: {key} must be finite, got {value!r}")
    lo, hi = meta["lo"], meta["hi"]
    if not lo <= value <= hi:
        raise ConfigError(f"{source}: {key} = {value!r} is out of range [{lo}, {hi}]")
    return int(value) if integer else float(value)


def _check_cross_field(p: VehicleParams, source: str) -> None:
    if any(s == 0 for s in p.geometry.spin_directions):
        raise ConfigError(f"{source}: geometry.spin_directions entries must be +1 or -1")
    if p.rotor.coaxial_pair_max_thrust_n > 2.0 * p.rotor.max_thrust_n:
        raise ConfigError(
            f"{source}: rotor.coaxial_pair_max_thrust_n exceeds twice rotor.max_thrust_n"
        )
    s = p.singularity
    if not s.phi_0_deg < s.phi_d_deg:
        raise ConfigError(f"{source}: singularity.phi_0_deg must be below singularity.phi_d_deg")
    if p.battery.cell_empty_v >= p.battery.cell_full_v:
        raise ConfigError(f"{source}: battery.cell_empty_v must be below battery.cell_full_v")
    if p.battery.critical_fraction > p.battery.low_fraction:
        raise ConfigError(
            f"{source}: battery.critical_fraction must not exceed battery.low_fraction"
        )
